#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    facade::fuzzing::entry_manifest(data);
});
