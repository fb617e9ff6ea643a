//! Faults (issue 13): `facade run` killed with SIGKILL at random points, bytes flipped
//! in cache files, truncated manifests and specs, a disk that fills up, two runs at once,
//! names from YAML that try to leave the output folder. Each test uses the small
//! Cornell box sequence (`farm::sequence_text("")`, 43 tasks) and holds what the faulted
//! cache ends up with against an uninterrupted run's: the same entries byte for byte
//! (but measured times), nothing left in `tmp/`, no temporary anywhere, every entry
//! whole, the same report figures.
//!
//! The random choices come from a fixed-seed xorshift, so a failure reproduces; the
//! figures each test measures are printed (`cargo test --release faults:: --
//! --nocapture`).

use crate::common::*;
use crate::farm::{assert_same_entries, planned, sequence_text};
use serde_json::Value;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// xorshift64* (Vigna): small, fast, and the same sequence on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in 0..n.
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn run_args<'a>(out: &'a str, cache: &'a str) -> [&'a str; 6] {
    ["run", "seq.yaml", "--output", out, "--cache", cache]
}

/// Every file and folder under `root`, relative to it, sorted.
fn tree(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd {
            let p = e.unwrap().path();
            out.push(p.strip_prefix(root).unwrap().to_path_buf());
            if p.is_dir() && !p.is_symlink() {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

/// What an interrupted write can leave under `root`: anything in a cache's `tmp/`, the
/// temporaries of write-then-rename (`.NAME.tmp-...`) and write probes, anywhere.
fn leftovers(root: &Path) -> Vec<String> {
    tree(root)
        .into_iter()
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            (p.starts_with("tmp") && p.components().count() == 2)
                || name.contains(".tmp-")
                || name.contains("probe")
        })
        .map(|p| p.display().to_string())
        .collect()
}

/// The entries in the making in a cache's `tmp/`.
fn tmp_names(cache: &Path) -> Vec<String> {
    std::fs::read_dir(cache.join("tmp")).map_or(Vec::new(), |d| {
        d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    })
}

/// Every folder in `entries/` is a whole entry: a key, a manifest, outputs that match it.
#[track_caller]
fn assert_entries_whole(cache: &Path) -> usize {
    let names: Vec<String> = std::fs::read_dir(cache.join("entries"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let c = facade::cache::Cache::open(cache).unwrap();
    let keys = c.entry_keys();
    assert_eq!(
        keys.len(),
        names.len(),
        "entries/ holds a non-entry: {names:?}"
    );
    for k in &keys {
        assert!(c.contains_valid(k), "entry {} is torn or corrupt", k.hex());
    }
    keys.len()
}

/// A cache as a finished run must leave it: nothing in `tmp/`, no temporary anywhere,
/// every entry whole and in early cutoff's index.
#[track_caller]
fn assert_sound(cache: &Path) {
    let left = leftovers(cache);
    assert!(
        left.is_empty(),
        "{} holds leftovers: {left:?}",
        cache.display()
    );
    assert_entries_whole(cache);
    assert_indexed(cache);
}

/// A run that follows finds everything whole: nothing corrupt, nothing to run.
#[track_caller]
fn assert_nothing_to_do(dir: &Path, out: &str, cache: &str) {
    let o = facade_ok(dir, &run_args(out, cache));
    assert!(!o.stderr.contains("corrupt"), "{}", o.stderr);
    let run = run_record(&dir.join(out));
    assert_eq!(run["tasks"]["run"], 0, "{}", run["tasks"]);
    assert_eq!(run["tasks"]["failed"], 0, "{}", run["tasks"]);
}

/// Every entry can be found by early cutoff: `content/<its content key>` names it.
#[track_caller]
fn assert_indexed(cache: &Path) {
    for e in std::fs::read_dir(cache.join("entries")).unwrap() {
        let e = e.unwrap();
        let key = e.file_name().to_string_lossy().into_owned();
        let m: Value =
            serde_json::from_slice(&std::fs::read(e.path().join("manifest.json")).unwrap())
                .unwrap();
        let ck = m["content_key"].as_str().unwrap();
        let named = std::fs::read_to_string(cache.join("content").join(ck)).unwrap_or_default();
        assert_eq!(
            named.trim(),
            key,
            "content/{ck} names the entry made from that content"
        );
    }
}

/// Fields of report.json that hold measured time (costs and what is made of them).
fn measured(key: &str) -> bool {
    [
        "core_s",
        "cost",
        "savings",
        "speedup",
        "price",
        "equal_error",
    ]
    .iter()
    .any(|m| key.contains(m))
}

fn strip_measured(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|k, _| !measured(k));
            m.values_mut().for_each(strip_measured);
        }
        Value::Array(a) => a.iter_mut().for_each(strip_measured),
        _ => {}
    }
}

/// The report's figures but the measured costs: what a run decides (verdicts, bias,
/// noise, FLIP), which must not depend on how the run went.
#[track_caller]
fn report_figures(out: &Path) -> Value {
    let mut v = read_json(&out.join("report/report.json"));
    strip_measured(&mut v);
    let shot = &v["shots"][0];
    assert!(
        shot["verdict"].is_string() && shot["bias_relmse"].is_number(),
        "the figures compared hold the verdict and the bias: {shot}"
    );
    v
}

/// Processes of `facade task run` on `cache` (the `process` backend's children, which
/// live on, orphaned, when their driver is killed).
fn task_processes(cache: &Path) -> Vec<u32> {
    let cache = cache.to_string_lossy().into_owned();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
                return false;
            };
            let args: Vec<String> = cmd
                .split(|b| *b == 0)
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            args.windows(2).any(|w| w == ["task", "run"]) && args.contains(&cache)
        })
        .collect()
}

/// Waits until no `facade task run` works on `cache`.
#[track_caller]
fn wait_for_task_processes(cache: &Path) {
    let start = Instant::now();
    while !task_processes(cache).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "orphaned `facade task run` processes on {} did not end: {:?}",
            cache.display(),
            task_processes(cache)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every task sleeps this long before it starts (`FACADE_INJECT_SLEEP`; every task id
/// has a `/`), which stretches a 0.3 s run to about a second so that kills land in it.
const SLEEP: &str = "/=0.02";
const KILL_ROUNDS: usize = 20;

#[test]
fn runs_killed_at_random_points_resume_to_an_uninterrupted_runs_cache() {
    let dir = sequence_dir("faults_kill", &sequence_text(""));
    // The uninterrupted run, as slow as the killed ones: its duration spreads the kills.
    let t = Instant::now();
    Ran::of(
        facade_command(&dir, &run_args("ref-out", "ref-cache")).env("FACADE_INJECT_SLEEP", SLEEP),
    )
    .succeeds();
    let full = t.elapsed();
    let cache = dir.join("cache");
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut killed, mut killed_with_tmp, mut most_tmp) = (0, 0, 0);
    let mut seen_tmp: Vec<String> = Vec::new();
    // How far the run had come (entries in the cache) at each kill.
    let mut points = Vec::new();
    let mut log = Vec::new();
    for round in 0..KILL_ROUNDS {
        // A killed run keeps what it finished, so each round goes on from where the last
        // stopped: kills after up to a sixth of the run (a round also spends some of it
        // starting and finding what is cached) walk the 20 rounds through the whole of
        // it, to the report. Every fourth round runs its tasks as child processes.
        let delay = full.mul_f64(rng.unit() / 6.0);
        let process = round % 4 == 3;
        let mut cmd = facade_command(&dir, &run_args("out", "cache"));
        if process {
            cmd.args(["--backend", "process"]);
        }
        let mut child: Child = cmd
            .env("FACADE_INJECT_SLEEP", SLEEP)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let ended_first = child.try_wait().unwrap().is_some();
        if !ended_first {
            child.kill().unwrap(); // SIGKILL
        }
        let status = child.wait().unwrap();
        let was_killed = status.signal() == Some(9);
        assert!(
            was_killed || status.success(),
            "round {round}: the run ended with {status:?}"
        );
        killed += usize::from(was_killed);
        if process {
            // Its children die with it (the kernel kills them: PR_SET_PDEATHSIG).
            wait_for_task_processes(&std::path::absolute(&cache).unwrap());
        }
        let tmp = tmp_names(&cache);
        if was_killed && !tmp.is_empty() {
            killed_with_tmp += 1;
        }
        most_tmp = most_tmp.max(tmp.len());
        seen_tmp.extend(tmp.iter().cloned());
        // Nothing torn: whatever is in entries/ is a whole entry.
        let entries = if cache.join("entries").is_dir() {
            assert_entries_whole(&cache)
        } else {
            0
        };
        if was_killed {
            points.push(entries);
        }
        log.push(format!(
            "{:.0} ms{}: {}, {entries} entries, {} in tmp/",
            delay.as_secs_f64() * 1e3,
            if process { " (process)" } else { "" },
            if was_killed { "killed" } else { "ended" },
            tmp.len()
        ));
    }
    eprintln!(
        "kill rounds (uninterrupted run {:.2} s):\n  {}",
        full.as_secs_f64(),
        log.join("\n  ")
    );
    assert!(
        killed >= KILL_ROUNDS * 3 / 5,
        "only {killed} of {KILL_ROUNDS} runs were killed before they ended"
    );
    // The kills landed all along the run, not all in its first moments. (That a kill
    // inside a task leaves nothing behind is also held exactly, by
    // `what_a_killed_run_left_in_tmp_is_removed_by_the_next_run`.)
    // (How far the rounds get depends on the machine's load: at least half the run.)
    points.sort_unstable();
    points.dedup();
    let total = cache_entries(&dir.join("ref-cache"));
    assert!(
        points.len() >= 8 && points.last() >= Some(&(total / 2)),
        "the kills landed at only {} points of the run's {total} entries: {points:?}",
        points.len()
    );
    // The resume completes, removes what the killed runs left in tmp/, and the cache is
    // the uninterrupted run's.
    facade_ok(&dir, &run_args("out", "cache"));
    assert_sound(&cache);
    assert_sound(&dir.join("ref-cache"));
    let out_left = leftovers(&dir.join("out"));
    assert!(
        out_left.is_empty(),
        "left in the output folder: {out_left:?}"
    );
    let still: Vec<&String> = seen_tmp
        .iter()
        .filter(|n| cache.join("tmp").join(n).exists())
        .collect();
    assert!(still.is_empty(), "left in tmp/ by killed runs: {still:?}");
    assert_nothing_to_do(&dir, "out", "cache");
    let plan = planned(&dir);
    assert_same_entries(&plan, &dir.join("ref-cache"), &cache);
    assert_eq!(
        report_figures(&dir.join("ref-out")),
        report_figures(&dir.join("out"))
    );
    eprintln!(
        "kill: {killed} of {KILL_ROUNDS} killed mid-run, {killed_with_tmp} with entries in the making (at most {most_tmp} in tmp/), resumed to the uninterrupted run's {} entries",
        plan.tasks.len()
    );
}

#[test]
fn what_a_killed_run_left_in_tmp_is_removed_by_the_next_run() {
    // Capture tiles slow enough (~0.5 s each) that both workers are inside one.
    let heavy = sequence_text("").replace(
        "resolution: 16, tiles: 2, spp: 2,",
        "resolution: 64, tiles: 2, spp: 1024,",
    );
    assert_ne!(heavy, sequence_text(""));
    let dir = sequence_dir("faults_tmp", &heavy);
    std::fs::write(dir.join("light.yaml"), sequence_text("")).unwrap();
    let cache = dir.join("cache");
    let mut child = facade_command(&dir, &run_args("out", "cache"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while tmp_names(&cache).len() < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(30) && child.try_wait().unwrap().is_none(),
            "the run never had two entries in the making"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    assert_eq!(child.wait().unwrap().signal(), Some(9));
    let left = tmp_names(&cache);
    assert_eq!(
        left.len(),
        2,
        "one entry in the making per worker: {left:?}"
    );
    // Another sequence on the same cache: the dead run's folders go when it takes the lock.
    facade_ok(
        &dir,
        &[
            "run",
            "light.yaml",
            "--output",
            "light-out",
            "--cache",
            "cache",
        ],
    );
    assert!(tmp_names(&cache).is_empty(), "{:?}", tmp_names(&cache));
    assert_sound(&cache);
    eprintln!("tmp: a killed run left {left:?}; the next run removed them");
}

/// Every file of every entry: (key, path inside the entry), sorted.
fn entry_files(cache: &Path) -> Vec<(String, PathBuf)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(cache.join("entries")).unwrap() {
        let e = e.unwrap();
        let key = e.file_name().to_string_lossy().into_owned();
        for p in tree(&e.path()) {
            if e.path().join(&p).is_file() {
                out.push((key.clone(), p));
            }
        }
    }
    out.sort();
    out
}

/// What a run did with the task of `key` (run.json).
#[track_caller]
fn status_of(out: &Path, key: &str) -> String {
    let run = run_record(out);
    run["records"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["key"] == key)
        .unwrap_or_else(|| panic!("run.json has no record of {key}"))["status"]
        .as_str()
        .unwrap()
        .to_string()
}

/// Quarantined entries of `key` in `trash/`.
fn in_trash(cache: &Path, key: &str) -> usize {
    std::fs::read_dir(cache.join("trash"))
        .unwrap()
        .filter(|e| {
            let n = e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .into_owned();
            n.starts_with(&format!("{key}-corrupt-")) && !n.ends_with(".reason.txt")
        })
        .count()
}

/// Damages one file of an entry, runs, and asserts that the entry was found corrupt,
/// moved to trash/ and rebuilt, and that the cache is sound again.
#[track_caller]
fn damage_and_repair(dir: &Path, key: &str, what: &str, damage: impl FnOnce(&mut Vec<u8>)) {
    let cache = dir.join("cache");
    let trashed = in_trash(&cache, key);
    let path = cache.join("entries").join(key).join(what);
    let mut bytes = std::fs::read(&path).unwrap();
    let before = bytes.clone();
    damage(&mut bytes);
    assert_ne!(bytes, before, "{what} of {key} was not changed");
    std::fs::write(&path, &bytes).unwrap();
    let o = facade_ok(dir, &run_args("out", "cache"));
    assert!(
        o.stderr.contains("corrupt cache entry of"),
        "{what} of {key} damaged, not found: {}",
        o.stderr
    );
    assert_eq!(status_of(&dir.join("out"), key), "run", "{what} of {key}");
    assert_eq!(in_trash(&cache, key), trashed + 1, "{key} quarantined");
    assert_sound(&cache);
}

const FLIP_ROUNDS: usize = 16;

#[test]
fn a_flipped_byte_in_any_entry_file_is_found_quarantined_and_rebuilt() {
    let dir = sequence_dir("faults_flip", &sequence_text(""));
    facade_ok(&dir, &run_args("ref-out", "ref-cache"));
    facade_ok(&dir, &run_args("out", "cache"));
    let cache = dir.join("cache");
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    let mut log = Vec::new();
    for _ in 0..FLIP_ROUNDS {
        let files = entry_files(&cache);
        let (key, what) = files[rng.below(files.len())].clone();
        let (at, mask) = (rng.next(), 1 + rng.below(255) as u8);
        let mut flipped = 0;
        damage_and_repair(&dir, &key, &what.to_string_lossy(), |b| {
            let i = (at % b.len() as u64) as usize;
            b[i] ^= mask;
            flipped = i;
        });
        log.push(format!(
            "{}/{} byte {flipped} ^ {mask:#04x}",
            &key[..8],
            what.display()
        ));
    }
    eprintln!("flip rounds:\n  {}", log.join("\n  "));
    // Damage chosen rather than drawn: a truncated manifest, a truncated output, a
    // manifest that still reads but with one figure changed (a task's rays), one
    // whitespace byte changed in a manifest (the same JSON, not the same bytes).
    let plan = planned(&dir);
    let key_of = |kind: facade::plan::TaskKind| {
        plan.tasks
            .iter()
            .find(|t| t.key_input.kind == kind)
            .unwrap()
            .key
            .hex()
    };
    let tile = key_of(facade::plan::TaskKind::CaptureTile);
    let render = key_of(facade::plan::TaskKind::ValidationRender);
    damage_and_repair(&dir, &tile, "manifest.json", |b| b.truncate(b.len() / 2));
    let output = entry_files(&cache)
        .into_iter()
        .find(|(k, p)| *k == render && p.starts_with("out"))
        .unwrap()
        .1;
    damage_and_repair(&dir, &render, &output.to_string_lossy(), |b| {
        b.truncate(b.len() - 1)
    });
    damage_and_repair(&dir, &tile, "manifest.json", |b| {
        let text = String::from_utf8(b.clone()).unwrap();
        let at = text.find("\"rays\": ").unwrap() + "\"rays\": ".len();
        b[at] = if b[at] == b'1' { b'2' } else { b'1' };
        serde_json::from_slice::<Value>(b).expect("still JSON");
    });
    damage_and_repair(&dir, &render, "manifest.json", |b| {
        let at = b.iter().position(|&c| c == b' ').unwrap();
        b[at] = b'\t';
        serde_json::from_slice::<Value>(b).expect("still JSON");
    });
    assert_nothing_to_do(&dir, "out", "cache");
    assert_same_entries(&plan, &dir.join("ref-cache"), &cache);
    assert_eq!(
        report_figures(&dir.join("ref-out")),
        report_figures(&dir.join("out"))
    );
    eprintln!("flip: {FLIP_ROUNDS} random flips and 4 chosen damages, each found and rebuilt");
}

#[test]
fn a_truncated_or_garbled_spec_is_written_again_and_runs_as_before() {
    let dir = sequence_dir("faults_spec", &sequence_text(""));
    facade_ok(&dir, &run_args("out", "cache"));
    let cache = dir.join("cache");
    let plan = planned(&dir);
    let spec = |key: &str| cache.join("specs").join(format!("{key}.json"));
    let mut rng = Rng(0x0123_4567_89AB_CDEF);
    let mut damaged = Vec::new();
    for (n, t) in plan
        .tasks
        .iter()
        .filter(|t| t.key_input.kind == facade::plan::TaskKind::CaptureTile)
        .take(4)
        .enumerate()
    {
        let key = t.key.hex();
        let before = std::fs::read(spec(&key)).unwrap();
        let mut b = before.clone();
        match n {
            // Truncated.
            0 => b.truncate(b.len() / 2),
            // A random byte flipped.
            1 => {
                let i = rng.below(b.len());
                b[i] ^= 1 + rng.below(255) as u8;
            }
            // Still a spec, of another tile: it would render the wrong pixels under this key.
            2 => {
                let text = String::from_utf8(b).unwrap();
                let tx = if text.contains("\"tx\": 0") {
                    text.replacen("\"tx\": 0", "\"tx\": 1", 1)
                } else {
                    text.replacen("\"tx\": 1", "\"tx\": 0", 1)
                };
                b = tx.into_bytes();
                serde_json::from_slice::<Value>(&b).expect("still JSON");
            }
            // Gone.
            _ => b.clear(),
        }
        assert_ne!(b, before);
        if b.is_empty() {
            std::fs::remove_file(spec(&key)).unwrap();
        } else {
            std::fs::write(spec(&key), &b).unwrap();
        }
        damaged.push((key, before));
    }
    let entries_before = crate::farm::entry_outputs(&cache);
    facade_ok(&dir, &run_args("out", "cache"));
    for (key, before) in &damaged {
        assert!(
            std::fs::read(spec(key)).unwrap() == *before,
            "the spec of {key} was written again"
        );
        // The repaired spec runs the task alone as before.
        std::fs::remove_dir_all(cache.join("entries").join(key)).unwrap();
        facade_ok(&dir, &["task", "run", key, "--cache", "cache"]);
        assert!(
            crate::farm::entry_outputs(&cache)[key] == entries_before[key],
            "{key}: the same entry"
        );
    }
    assert_sound(&cache);
    assert_nothing_to_do(&dir, "out", "cache");
}

/// A tmpfs mounted on a folder for as long as this lives (unmounted when dropped, even
/// when a test fails).
struct Tmpfs(PathBuf);

impl Tmpfs {
    #[track_caller]
    fn mount(at: &Path, bytes: u64) -> Tmpfs {
        std::fs::create_dir_all(at).unwrap();
        let o = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(at)
            .output()
            .unwrap_or_else(|e| panic!("cannot run mount (the disk-full test needs it): {e}"));
        assert!(
            o.status.success(),
            "cannot mount a tmpfs on {} (the disk-full test needs root): {}",
            at.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        Tmpfs(at.to_path_buf())
    }

    #[track_caller]
    fn resize(&self, bytes: u64) {
        let o = std::process::Command::new("mount")
            .args(["-o", &format!("remount,size={bytes}")])
            .arg(&self.0)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }

    /// Bytes in use.
    fn used(&self) -> u64 {
        let c = std::ffi::CString::new(self.0.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: statvfs fills the struct we own from a NUL-terminated path.
        let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
        assert_eq!(unsafe { libc::statvfs(c.as_ptr(), &mut s) }, 0);
        (s.f_blocks - s.f_bfree) * s.f_frsize
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = std::process::Command::new("umount")
            .arg(&self.0)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            // Busy (a process still in it): detach it now, the kernel frees it later.
            let _ = std::process::Command::new("umount")
                .arg("-l")
                .arg(&self.0)
                .status();
        }
    }
}

#[test]
fn a_full_disk_fails_the_run_with_the_path_keeps_the_cache_valid_and_resumes() {
    let dir = sequence_dir("faults_disk", &sequence_text(""));
    // How much a whole run takes on a tmpfs (cache and output).
    let big = Tmpfs::mount(&dir.join("big"), 64 << 20);
    let (ref_out, ref_cache) = (dir.join("big/out"), dir.join("big/cache"));
    facade_ok(
        &dir,
        &run_args(ref_out.to_str().unwrap(), ref_cache.to_str().unwrap()),
    );
    let need = big.used();
    assert!(need > 100 << 10, "a whole run takes {need} bytes");
    let plan = planned(&dir);
    let mut log = Vec::new();
    for (i, fraction) in [0.3, 0.6, 0.9].into_iter().enumerate() {
        let at = dir.join(format!("small{i}"));
        let size = ((need as f64 * fraction) as u64).div_ceil(4096) * 4096;
        let small = Tmpfs::mount(&at, size);
        let (out, cache) = (at.join("out"), at.join("cache"));
        let args = run_args(out.to_str().unwrap(), cache.to_str().unwrap());
        let o = facade_exits(&dir, &args, 1);
        // The error says what happened and to which file.
        let full_line = o
            .stderr
            .lines()
            .find(|l| l.contains("No space left on device"))
            .unwrap_or_else(|| panic!("no disk-full error: {}", o.stderr));
        assert!(
            full_line.contains(at.to_str().unwrap()),
            "the error names the file: {full_line}"
        );
        let last = o.stderr.lines().last().unwrap();
        assert!(last.starts_with("error: "), "{}", o.stderr);
        // The cache is valid as it is, and nothing half-written is in either folder.
        assert_sound(&cache);
        assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
        // Space is back: the run completes, to an uninterrupted run's entries.
        small.resize(64 << 20);
        facade_ok(&dir, &args);
        assert_sound(&cache);
        assert_same_entries(&plan, &ref_cache, &cache);
        let o = facade_ok(&dir, &args);
        assert!(!o.stderr.contains("corrupt"), "{}", o.stderr);
        assert_eq!(run_record(&out)["tasks"]["run"], 0);
        log.push(format!(
            "{size} bytes ({:.0}% of {need}): {last}",
            fraction * 100.0
        ));
    }
    eprintln!("disk full:\n  {}", log.join("\n  "));
}

/// Starts `facade ARGS` slowed down, and waits until it has begun running tasks (so it
/// holds its locks); its stderr is drained on a thread that returns it.
fn start_slow_run(dir: &Path, args: &[&str]) -> (Child, std::thread::JoinHandle<String>) {
    let mut child = facade_command(dir, args)
        .env("FACADE_INJECT_SLEEP", "capture_tile=0.1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines() {
            let line = line.unwrap();
            if line.contains("] start ") {
                let _ = tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    rx.recv_timeout(Duration::from_secs(30))
        .expect("the first run started no task");
    (child, reader)
}

#[test]
fn a_second_run_on_a_busy_cache_or_output_folder_is_refused_at_once() {
    let dir = sequence_dir("faults_busy", &sequence_text(""));
    let (mut first, first_err) = start_slow_run(&dir, &run_args("out-a", "cache"));
    // The same cache, another output folder.
    let t = Instant::now();
    let o = facade_exits(&dir, &run_args("out-b", "cache"), 75);
    let refused_in = t.elapsed();
    let message = o.stderr.trim();
    assert!(
        message.contains("another facade run is using the cache cache")
            && message.contains("cache/lock")
            && !message.contains("invalid argument"),
        "{message}"
    );
    assert!(
        refused_in < Duration::from_secs(5),
        "refused after {refused_in:?}"
    );
    assert!(!dir.join("out-b/run.json").exists());
    // Another cache, the same output folder: refused before it touches its cache.
    let o = facade_exits(&dir, &run_args("out-a", "cache-c"), 75);
    let message2 = o.stderr.trim().to_string();
    assert!(
        message2.contains("another facade run is writing to the output folder out-a")
            && message2.contains("out-a/.lock"),
        "{message2}"
    );
    assert!(!dir.join("cache-c").exists(), "{message2}");
    let still_running = first.try_wait().unwrap().is_none();
    assert!(
        first.wait().unwrap().success(),
        "{}",
        first_err.join().unwrap()
    );
    let run = run_record(&dir.join("out-a"));
    assert_eq!(run["tasks"]["run"], 43);
    assert_eq!(
        run["cache"],
        std::fs::canonicalize(dir.join("cache"))
            .unwrap()
            .to_str()
            .unwrap()
    );
    // Once it is done, both go through.
    facade_ok(&dir, &run_args("out-b", "cache"));
    assert_eq!(run_record(&dir.join("out-b"))["tasks"]["run"], 0);
    facade_ok(&dir, &run_args("out-a", "cache-c"));
    assert_sound(&dir.join("cache"));
    assert_sound(&dir.join("cache-c"));
    eprintln!(
        "busy: refused in {:.0} ms (first run still running: {still_running}):\n  {message}\n  {message2}",
        refused_in.as_secs_f64() * 1e3
    );
}

#[test]
fn names_from_yaml_write_nothing_outside_the_output_and_cache_folders() {
    // Frames rendered (tiny), so that shot names become folders and files.
    let shot = |name: &str| {
        crate::farm::shot()
            .replace("name: sh010", &format!("name: {name:?}"))
            .replace("frames: [1, 10]", "frames: [1, 2]")
            .replace("frame: 10,", "frame: 2,")
            .replace("resolution_scale: 0.1", "resolution_scale: 1")
    };
    let names = [
        "../../escape".to_string(),
        "..".into(),
        ".".into(),
        "/abs/olute".into(),
        "a\\b".into(),
        "~".into(),
        "-rf".into(),
        "é".repeat(60),
        "x".repeat(200),
    ];
    let shots: String = names.iter().map(|n| shot(n)).collect();
    let text = sequence_text(&shots)
        .replace("sequence: farm", "sequence: \"../../seqname\"")
        .replace(
            "set: set.yaml\n",
            "set: set.yaml\nresolution: [32, 18]\nspp: 1\nframes: { render: true, chunk: 1 }\n",
        );
    let dir = sequence_dir("faults_names", &text);
    let outside = |d: &Path| -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| ["escape", "seqname", "olute"].iter().any(|s| n.contains(s)))
            .collect()
    };
    facade_ok(&dir, &["run", "seq.yaml", "--output", "out"]);
    facade_ok(&dir, &["report", "out"]);
    facade_ok(&dir, &["export", "openjd", "seq.yaml", "--out", "job.yaml"]);
    let mut top: Vec<String> = std::fs::read_dir(&*dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    top.sort();
    assert_eq!(
        top,
        [".facade-cache", "job.yaml", "out", "seq.yaml", "set.yaml"],
        "written beside the output and cache"
    );
    assert!(outside(dir.parent().unwrap()).is_empty());
    assert!(outside(&std::env::temp_dir()).is_empty());
    // File names stay well under NAME_MAX (255 bytes), and each shot has its own folder
    // with its own frames.
    for root in [dir.join("out"), dir.join(".facade-cache")] {
        for p in tree(&root) {
            let n = p.file_name().unwrap().len();
            assert!(n <= 240, "{} bytes: {}", n, p.display());
        }
    }
    let folders = std::fs::read_dir(dir.join("out/shots")).unwrap().count();
    assert_eq!(folders, names.len() + 1, "sh010 and each named shot");
    for e in std::fs::read_dir(dir.join("out/shots")).unwrap() {
        let e = e.unwrap();
        let frames = if e.file_name() == "sh010" { 10 } else { 2 };
        assert_eq!(
            std::fs::read_dir(e.path()).unwrap().count(),
            frames,
            "{}",
            e.path().display()
        );
    }
    let pictures = std::fs::read_dir(dir.join("out/report/img"))
        .unwrap()
        .count();
    assert_eq!(
        pictures,
        (names.len() + 1) * 2 * 3,
        "three pictures of two frames of every shot"
    );
    // Names that read alike once made safe get folders of their own (a hash of the name).
    let clash = sequence_text(&format!("{}{}", shot("a/b"), shot("a b")));
    std::fs::write(dir.join("clash.yaml"), clash).unwrap();
    facade_ok(&dir, &["plan", "clash.yaml"]);
}
