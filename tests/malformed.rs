//! Malformed input (issue 13): a corpus of broken scene, sequence, OBJ and EXR files,
//! made deterministically from valid seeds (truncations, every number replaced by
//! values out of range or out of type, lines deleted, duplicated and re-indented, bytes
//! a YAML file must not hold, alias bombs, deep nesting, huge names, non-regular
//! files), each given to the binary as a user would. Each must either be accepted, or
//! be refused with exit code 2, a message naming the file at fault (and a line and
//! column when it is YAML), no panic, and nothing written; a sequence that `plan`
//! refuses, `run` refuses too, writing no cache and no output. A hang (over 30 s) or
//! any other exit is a failure.
//!
//! `FACADE_MALFORMED_KEEP=DIR` keeps the corpus in DIR (one folder per case) to be
//! rerun by hand.

use crate::common::*;
use facade::exr_io::{self, ChannelSamples, OutChannel, Window};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(30);

/// What a case gives the binary.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Input {
    /// `scene.yaml` (beside it `tri.obj` and `sky.exr`), through `facade render`.
    Scene,
    /// `seq.yaml` with its set `set.yaml`, through `facade plan`, then `facade run`.
    Sequence,
}

/// One malformed input: its files (name, bytes), which one is at fault, and how made.
struct Case {
    name: String,
    input: Input,
    files: Vec<(String, Vec<u8>)>,
    /// The file the error must name.
    at_fault: String,
    /// Whether that file is YAML (so the error must give a line and column).
    yaml: bool,
    /// Set up after the files are written (non-regular files).
    special: Option<MakeSpecial>,
}

/// Makes a non-regular file at a path.
type MakeSpecial = fn(&Path);

/// A scene using every file kind the loader reads: an OBJ and an environment map.
const SCENE_WITH_FILES: &str = "materials:
  grey: { diffuse: [0.6, 0.6, 0.6] }
  lamp: { diffuse: [0, 0, 0] }
objects:
  - name: tri
    shape: obj
    file: tri.obj
    material: grey
    transform: { scale: [2, 2, 2], rotate: { axis: [0, 1, 0], degrees: 30 }, translate: [0, 0, -1] }
  - shape: rectangle
    material: lamp
    emission: [4, 4, 4]
    transform: { matrix: [[0.2, 0, 0, 0], [0, 0, -0.2, 1], [0, 0.2, 0, 0]] }
environment:
  map: sky.exr
  scale: 1.5
  transform: { matrix: [[-4.37114e-08, 0, 1, 0], [0, 1, 0, 0], [-1, 0, -4.37114e-08, 0], [0, 0, 0, 1]] }
sun: { direction: [1, 2, 1], irradiance: [3, 3, 3], angular_diameter: 0.53 }
cameras:
  main: { position: [0, 0, 3], look_at: [0, 0, 0], fov: 40, resolution: [8, 6] }
  side: { position: [3, 0, 0], look_at: [0, 0, 0], fov: 40, fov_axis: x, resolution: [4, 4] }
";

const OBJ: &str = "# a quad and a triangle\no quad\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/1/1\ng tri\nv 0 0 1\nf -1 1 2\n";

fn sky_exr(dir: &Path) -> Vec<u8> {
    let path = dir.join("sky-seed.exr");
    let (w, h) = (8u32, 4u32);
    let mut ch = [Vec::new(), Vec::new(), Vec::new()];
    for y in 0..h {
        for x in 0..w {
            ch[0].push(1.0 + x as f32 * 0.1);
            ch[1].push(if y < 2 { 2.0 } else { 0.0 });
            ch[2].push(0.5);
        }
    }
    let [r, g, b] = ch;
    let out = |n: &str, v| OutChannel {
        name: n.into(),
        samples: ChannelSamples::F32(v),
    };
    let window = Window {
        x: 0,
        y: 0,
        width: w,
        height: h,
        full_width: w,
        full_height: h,
    };
    exr_io::write(&path, window, vec![out("R", r), out("G", g), out("B", b)]).unwrap();
    std::fs::read(&path).unwrap()
}

/// Small deterministic generator (xorshift*), so the corpus is the same on every run.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) % n as u64) as usize
    }
}

/// Replacements for a number: out of range, out of f32, out of type, not finite.
const NUMBER_SWAPS: [&str; 16] = [
    "-1",
    "0",
    "1e39",
    "-1e39",
    ".nan",
    ".inf",
    "-.inf",
    "1e9",
    "4294967296",
    "18446744073709551616",
    "\"text\"",
    "[]",
    "{}",
    "~",
    "true",
    "0x7fffffff",
];

/// Replacements for a word value (a name, a shape, a file).
const WORD_SWAPS: [&str; 8] = [
    "missing",
    "\"\"",
    "[1, 2]",
    "{ a: 1 }",
    "~",
    "/dev/null",
    "../../../../etc/passwd",
    "\"a\\0b\"",
];

/// Byte ranges of the numbers in `text` (outside comments).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut in_comment = false;
    while i < b.len() {
        let c = b[i];
        if c == b'#' {
            in_comment = true;
        }
        if c == b'\n' {
            in_comment = false;
        }
        let starts = (c.is_ascii_digit()
            || (c == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)))
            && (i == 0 || matches!(b[i - 1], b' ' | b'[' | b','));
        if starts && !in_comment {
            let mut j = i + 1;
            while j < b.len()
                && (b[j].is_ascii_alphanumeric() || matches!(b[j], b'.' | b'-' | b'+'))
            {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of the word values in `text`: after `key: `, a bare word.
fn words(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        let mut search = 0;
        while let Some(p) = line[search..].find(": ") {
            let s = search + p + 2;
            let e = s + line[s..]
                .find(|c: char| !(c.is_ascii_alphanumeric() || "._-/:".contains(c)))
                .unwrap_or(line.len() - s);
            if e > s && !line.as_bytes()[s].is_ascii_digit() && line.as_bytes()[s] != b'-' {
                out.push((at + s, at + e));
            }
            search = e.max(s);
        }
        at += line.len();
    }
    out
}

fn splice(text: &str, (s, e): (usize, usize), with: &str) -> String {
    format!("{}{with}{}", &text[..s], &text[e..])
}

/// The YAML mutations of `seed`: (what, bytes).
fn yaml_mutations(seed: &str, rng: &mut Rng) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = Vec::new();
    let b = seed.as_bytes();
    for k in 1..16 {
        let at = b.len() * k / 16;
        out.push((format!("truncated at byte {at}"), b[..at].to_vec()));
    }
    for (n, range) in numbers(seed).into_iter().enumerate() {
        for swap in [NUMBER_SWAPS[n % 16], NUMBER_SWAPS[rng.below(16)]] {
            let what = format!("number {n} `{}` -> `{swap}`", &seed[range.0..range.1]);
            out.push((what, splice(seed, range, swap).into_bytes()));
        }
    }
    for (n, range) in words(seed).into_iter().enumerate() {
        let swap = WORD_SWAPS[(n + rng.below(8)) % 8];
        let what = format!("word {n} `{}` -> `{swap}`", &seed[range.0..range.1]);
        out.push((what, splice(seed, range, swap).into_bytes()));
    }
    let lines: Vec<&str> = seed.split_inclusive('\n').collect();
    for i in 0..lines.len() {
        let mut without = lines.clone();
        without.remove(i);
        out.push((
            format!("line {} deleted", i + 1),
            without.concat().into_bytes(),
        ));
        if i % 2 == 0 {
            let mut doubled = lines.clone();
            doubled.insert(i, lines[i]);
            out.push((
                format!("line {} doubled", i + 1),
                doubled.concat().into_bytes(),
            ));
        }
        if i % 3 == 0 {
            let mut shifted = lines.clone();
            let s = format!(" {}", lines[i]);
            shifted[i] = &s;
            out.push((
                format!("line {} indented", i + 1),
                shifted.concat().into_bytes(),
            ));
        }
    }
    let mid = seed[seed.len() / 2..]
        .find('\n')
        .map_or(seed.len(), |p| seed.len() / 2 + p + 1);
    let insert = |what: &str, bytes: &[u8]| {
        let mut v = b[..mid].to_vec();
        v.extend_from_slice(bytes);
        v.extend_from_slice(&b[mid..]);
        (what.to_string(), v)
    };
    out.push(insert("a tab", b"\tx: 1\n"));
    out.push(insert("a NUL byte", b"x: \0\n"));
    out.push(insert("invalid UTF-8", b"x: \xff\xfe\n"));
    out.push(insert("a document end", b"...\n"));
    out.push(insert("a second document", b"---\nx: 1\n"));
    out.push(insert("an unknown key", b"colour_grade: warm\n"));
    out.push(insert("a duplicate anchor", b"x: &a 1\ny: &a 2\nz: *a\n"));
    out.push(insert("an undefined alias", b"x: *nowhere\n"));
    out.push(insert("a tag", b"x: !!binary aGVsbG8=\n"));
    out.push(insert("a complex key", b"? [1, 2]\n: 3\n"));
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend_from_slice(b);
    out.push(("a byte-order mark".into(), bom));
    out.push((
        "CRLF line ends".into(),
        seed.replace('\n', "\r\n").into_bytes(),
    ));
    out.push(("empty".into(), Vec::new()));
    out.push(("only a comment".into(), b"# nothing\n".to_vec()));
    out.push(("a list at the top".into(), b"- 1\n- 2\n".to_vec()));
    out.push(("a scalar at the top".into(), b"42\n".to_vec()));
    out.push((
        "random bytes".into(),
        (0..4096).map(|_| rng.below(256) as u8).collect(),
    ));
    let mut bomb = String::from("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n");
    for (k, p) in ["b", "c", "d", "e", "f", "g", "h", "i"]
        .iter()
        .zip(["a", "b", "c", "d", "e", "f", "g", "h"])
    {
        bomb +=
            &format!("{k}: &{k} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n");
    }
    out.push((
        "an alias bomb (1e9 values)".into(),
        format!("{bomb}{seed}").into_bytes(),
    ));
    let deep = format!("deep: {}1{}\n", "[".repeat(100_000), "]".repeat(100_000));
    out.push((
        "nesting 1e5 deep".into(),
        format!("{deep}{seed}").into_bytes(),
    ));
    let many = (0..200_000)
        .map(|i| format!("k{i}: {i}\n"))
        .collect::<String>();
    out.push((
        "200,000 unknown keys".into(),
        format!("{many}{seed}").into_bytes(),
    ));
    out.push((
        "a 2 MB file of one line".into(),
        format!("x: \"{}\"\n", "a".repeat(2 << 20)).into_bytes(),
    ));
    out
}

fn obj_mutations(rng: &mut Rng) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = Vec::new();
    let b = OBJ.as_bytes();
    for k in 1..8 {
        let at = b.len() * k / 8;
        out.push((format!("OBJ truncated at byte {at}"), b[..at].to_vec()));
    }
    for (n, range) in numbers(OBJ).into_iter().enumerate() {
        let swap = [
            "1e39",
            "nan",
            "-0",
            "99",
            "-99",
            "0",
            "x",
            "1/1/1/1",
            "18446744073709551616",
        ][(n + rng.below(9)) % 9];
        let what = format!("OBJ number {n} `{}` -> `{swap}`", &OBJ[range.0..range.1]);
        out.push((what, splice(OBJ, range, swap).into_bytes()));
    }
    out.push((
        "OBJ of random bytes".into(),
        (0..2048).map(|_| rng.below(256) as u8).collect(),
    ));
    out.push((
        "OBJ with a face of 1e5 corners".into(),
        format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nf{}\n", " 1 2 3".repeat(33_334)).into_bytes(),
    ));
    out.push((
        "OBJ face index near 2^63".into(),
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9223372036854775807\n".to_vec(),
    ));
    out.push((
        "OBJ normal index near 2^64/3".into(),
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//6148914691236517206 2//1 3//1\n".to_vec(),
    ));
    out.push((
        "OBJ invalid UTF-8".into(),
        b"v 0 0 0\nv 1 0 0\nv 0 1 \xff\nf 1 2 3\n".to_vec(),
    ));
    out
}

fn exr_mutations(seed: &[u8], rng: &mut Rng) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = Vec::new();
    for k in 1..10 {
        let at = seed.len() * k / 10;
        out.push((format!("EXR truncated at byte {at}"), seed[..at].to_vec()));
    }
    // Each header byte in turn (the header is where sizes live), then random bytes.
    let header = seed.len().min(330);
    for i in (8..header).step_by(6) {
        let mut v = seed.to_vec();
        v[i] ^= 0x80 | rng.below(128) as u8;
        out.push((format!("EXR header byte {i} flipped"), v));
    }
    for _ in 0..16 {
        let mut v = seed.to_vec();
        let i = rng.below(v.len());
        v[i] = rng.below(256) as u8;
        out.push((format!("EXR byte {i} changed"), v));
    }
    out.push((
        "EXR of random bytes".into(),
        (0..1024).map(|_| rng.below(256) as u8).collect(),
    ));
    out
}

fn fifo(at: &Path) {
    let c = std::ffi::CString::new(at.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) },
        0,
        "mkfifo {}",
        at.display()
    );
}

fn corpus(dir: &Path) -> Vec<Case> {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let cornell = std::fs::read_to_string(cornell_yaml()).unwrap();
    let sky = sky_exr(dir);
    let scene_files = |scene: Vec<u8>, obj: Vec<u8>, exr: Vec<u8>| {
        vec![
            ("scene.yaml".to_string(), scene),
            ("tri.obj".to_string(), obj),
            ("sky.exr".to_string(), exr),
        ]
    };
    let mut cases = Vec::new();
    let mut add = |name: String, input, files, at_fault: &str, yaml, special| {
        cases.push(Case {
            name,
            input,
            files,
            at_fault: at_fault.to_string(),
            yaml,
            special,
        })
    };
    for (what, bytes) in yaml_mutations(SCENE_WITH_FILES, &mut rng) {
        let files = scene_files(bytes, OBJ.into(), sky.clone());
        add(
            format!("scene: {what}"),
            Input::Scene,
            files,
            "scene.yaml",
            true,
            None,
        );
    }
    for (what, bytes) in yaml_mutations(&cornell, &mut rng) {
        let files = scene_files(bytes, OBJ.into(), sky.clone());
        add(
            format!("cornell: {what}"),
            Input::Scene,
            files,
            "scene.yaml",
            true,
            None,
        );
    }
    for (what, bytes) in obj_mutations(&mut rng) {
        let files = scene_files(SCENE_WITH_FILES.into(), bytes, sky.clone());
        add(
            format!("obj: {what}"),
            Input::Scene,
            files,
            "tri.obj",
            false,
            None,
        );
    }
    for (what, bytes) in exr_mutations(&sky, &mut rng) {
        let files = scene_files(SCENE_WITH_FILES.into(), OBJ.into(), bytes);
        add(
            format!("exr: {what}"),
            Input::Scene,
            files,
            "sky.exr",
            false,
            None,
        );
    }
    let sequence = crate::farm::sequence_text("");
    let set = cornell.clone();
    for (what, bytes) in yaml_mutations(&sequence, &mut rng) {
        let files = vec![
            ("seq.yaml".to_string(), bytes),
            ("set.yaml".to_string(), set.clone().into_bytes()),
        ];
        add(
            format!("sequence: {what}"),
            Input::Sequence,
            files,
            "seq.yaml",
            true,
            None,
        );
    }
    for (what, bytes) in yaml_mutations(&set, &mut rng).into_iter().step_by(3) {
        let files = vec![
            ("seq.yaml".to_string(), sequence.clone().into_bytes()),
            ("set.yaml".to_string(), bytes),
        ];
        add(
            format!("set: {what}"),
            Input::Sequence,
            files,
            "set.yaml",
            true,
            None,
        );
    }
    // Non-regular files where a regular one is expected.
    let specials: [(&str, MakeSpecial); 3] = [
        ("a FIFO", |p| fifo(p)),
        ("a directory", |p| std::fs::create_dir(p).unwrap()),
        ("/dev/zero", |p| {
            std::os::unix::fs::symlink("/dev/zero", p).unwrap()
        }),
    ];
    for (kind, make) in specials {
        for file in ["scene.yaml", "tri.obj", "sky.exr"] {
            let files = scene_files(SCENE_WITH_FILES.into(), OBJ.into(), sky.clone())
                .into_iter()
                .filter(|(n, _)| n != file)
                .collect();
            add(
                format!("{file} is {kind}"),
                Input::Scene,
                files,
                file,
                false,
                Some(make),
            );
        }
        for file in ["seq.yaml", "set.yaml"] {
            let files = [("seq.yaml", sequence.as_str()), ("set.yaml", set.as_str())]
                .into_iter()
                .filter(|(n, _)| *n != file)
                .map(|(n, t)| (n.to_string(), t.as_bytes().to_vec()))
                .collect();
            add(
                format!("{file} is {kind}"),
                Input::Sequence,
                files,
                file,
                false,
                Some(make),
            );
        }
    }
    cases
}

/// How one command went.
struct Outcome {
    code: Option<i32>,
    stderr: String,
    timed_out: bool,
}

fn run_for(dir: &Path, args: &[&str]) -> Outcome {
    let err_path = dir.join(".stderr");
    let err = std::fs::File::create(&err_path).unwrap();
    let mut child = Command::new(facade_bin())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    std::fs::remove_file(&err_path).unwrap();
    Outcome {
        code: status.and_then(|s| s.code()),
        stderr,
        timed_out: status.is_none(),
    }
}

/// Whether a refusal is a clean one; `Err` says what is wrong with it.
fn clean_refusal(case: &Case, o: &Outcome) -> Result<(), String> {
    if o.stderr.contains("panicked") || o.stderr.contains("RUST_BACKTRACE") {
        return Err("panicked".into());
    }
    if !o.stderr.contains(&case.at_fault) {
        return Err(format!("the message does not name {}", case.at_fault));
    }
    let located = o.stderr.lines().any(|l| {
        l.find(&format!("{}:", case.at_fault)).is_some_and(|p| {
            let rest = &l[p + case.at_fault.len() + 1..];
            let mut parts = rest.splitn(3, ':');
            parts.next().is_some_and(|n| n.parse::<u64>().is_ok())
                && parts.next().is_some_and(|n| n.parse::<u64>().is_ok())
        })
    });
    if case.yaml && !located {
        return Err("no line and column".into());
    }
    Ok(())
}

/// The files a case's folder holds beyond its own inputs.
fn written(dir: &Path, case: &Case) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !case.files.iter().any(|(f, _)| f == n) && n != &case.at_fault)
        .collect();
    out.sort();
    out
}

/// Runs one case in `dir`: `Ok(true)` accepted, `Ok(false)` refused cleanly, `Err` wrong.
fn check(case: &Case, dir: &Path) -> Result<bool, String> {
    std::fs::create_dir_all(dir).unwrap();
    for (name, bytes) in &case.files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    if let Some(make) = case.special {
        make(&dir.join(&case.at_fault));
    }
    let judge = |what: &str, o: &Outcome| -> Result<bool, String> {
        if o.timed_out {
            return Err(format!("{what}: no answer in {TIMEOUT:?}"));
        }
        match o.code {
            Some(0) => Ok(true),
            Some(2) => clean_refusal(case, o)
                .map(|()| false)
                .map_err(|e| format!("{what}: {e}:\n{}", o.stderr)),
            c => Err(format!("{what}: exit {c:?}:\n{}", o.stderr)),
        }
    };
    match case.input {
        Input::Scene => {
            let o = run_for(
                dir,
                &[
                    "render",
                    "scene.yaml",
                    "--spp",
                    "1",
                    "--tile",
                    "0,0,1,1",
                    "--threads",
                    "1",
                    "--out",
                    "out.exr",
                ],
            );
            let accepted = judge("render", &o)?;
            let extra = written(dir, case);
            if accepted != extra.contains(&"out.exr".to_string())
                || (!accepted && !extra.is_empty())
            {
                return Err(format!("render exit {:?} left {extra:?}", o.code));
            }
            Ok(accepted)
        }
        Input::Sequence => {
            let o = run_for(dir, &["plan", "seq.yaml"]);
            let accepted = judge("plan", &o)?;
            if !written(dir, case).is_empty() {
                return Err(format!("plan wrote {:?}", written(dir, case)));
            }
            if !accepted {
                // Whatever plan refuses, run refuses, before writing anything.
                let r = run_for(
                    dir,
                    &["run", "seq.yaml", "--output", "out", "--cache", "cache"],
                );
                if judge("run", &r)? {
                    return Err(format!(
                        "plan refused it ({}) but run accepted it",
                        o.stderr.trim()
                    ));
                }
                if !written(dir, case).is_empty() {
                    return Err(format!("run refused it but wrote {:?}", written(dir, case)));
                }
            }
            Ok(accepted)
        }
    }
}

#[test]
fn every_malformed_input_is_accepted_or_refused_cleanly() {
    let root = temp_dir("malformed");
    let cases = corpus(&root);
    let keep = std::env::var_os("FACADE_MALFORMED_KEEP").map(PathBuf::from);
    let base = keep.clone().unwrap_or_else(|| root.to_path_buf());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(usize, Result<bool, String>)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(case) = cases.get(i) else { break };
                        let dir = base.join(format!("{i:04}"));
                        done.push((i, check(case, &dir)));
                        if keep.is_none() {
                            let _ = std::fs::remove_dir_all(&dir);
                        } else {
                            std::fs::write(dir.join("CASE"), format!("{}\n", case.name)).unwrap();
                        }
                    }
                    done
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap())
            .collect()
    });
    let accepted = results
        .iter()
        .filter(|(_, r)| matches!(r, Ok(true)))
        .count();
    let refused = results
        .iter()
        .filter(|(_, r)| matches!(r, Ok(false)))
        .count();
    let mut wrong: Vec<_> = results
        .iter()
        .filter_map(|(i, r)| r.as_ref().err().map(|e| (*i, e)))
        .collect();
    wrong.sort();
    let by = |input| cases.iter().filter(|c| c.input == input).count();
    eprintln!(
        "malformed inputs: {} cases ({} scenes, OBJs and EXRs through render; {} sequences and sets through plan and run): {accepted} accepted, {refused} refused cleanly, {} wrong",
        cases.len(),
        by(Input::Scene),
        by(Input::Sequence),
        wrong.len()
    );
    let report: Vec<String> = wrong
        .iter()
        .take(20)
        .map(|(i, e)| format!("case {i:04} ({}): {e}", cases[*i].name))
        .collect();
    assert!(
        wrong.is_empty(),
        "{} of {} cases handled wrongly:\n{}",
        wrong.len(),
        cases.len(),
        report.join("\n\n")
    );
    // The corpus must exercise refusals, not only valid variations.
    assert!(
        refused * 2 > cases.len(),
        "only {refused} of {} cases were refused",
        cases.len()
    );
}
