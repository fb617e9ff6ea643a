//! Atomic file writes: write beside the target under a temporary name, flush to disk,
//! then rename over the target. A crash or a kill leaves the old file or the new one,
//! never a torn one. A leftover temporary is named so that it is obviously one and so
//! that whoever finds it can tell whether its writer is still alive:
//! `.NAME.tmp-HOST.PID.N` ([`sweep_stale_temporaries`] removes those of dead processes
//! of this host).

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The marker between a target's name and its writer in a temporary's name.
const MARK: &str = ".tmp-";

/// Bytes of the target's name a temporary keeps: with the host (at most 64 bytes), the
/// process id and a counter it stays far below NAME_MAX (255).
const STEM_BYTES: usize = 96;

/// A fresh temporary name beside `target` (unique across the threads of this process
/// and the processes of this host; the host tells hosts sharing a folder apart).
pub(crate) fn temporary_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut cut = name.len().min(STEM_BYTES);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    target.with_file_name(format!(
        ".{}{MARK}{}.{}.{}",
        &name[..cut],
        host_name(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// The host and process that wrote a temporary named by [`temporary_path`].
fn temporary_owner(name: &str) -> Option<(&str, i32)> {
    let rest = name.strip_prefix('.')?;
    let mut parts = rest.rsplitn(3, '.');
    let (_n, pid, rest) = (parts.next()?, parts.next()?, parts.next()?);
    let (_, host) = rest.rsplit_once(MARK)?;
    Some((host, pid.parse().ok()?))
}

/// Removes the temporaries in `dir` (not below it) that processes of this host left
/// when they died mid-write; returns how many. Those of live processes, and of other
/// hosts, are left alone.
pub(crate) fn sweep_stale_temporaries(dir: &Path) -> usize {
    let host = host_name();
    let mut removed = 0;
    for e in fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
    {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some((h, pid)) = temporary_owner(&name) else {
            continue;
        };
        if h == host && !process_alive(pid) && fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

pub(crate) fn write_atomically(
    target: &Path,
    fill: impl FnOnce(&mut File) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = temporary_path(target);
    let result = (|| {
        let mut file = File::create(&tmp)?;
        fill(&mut file)?;
        file.flush()?;
        file.sync_all()?;
        fs::rename(&tmp, target)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

pub(crate) fn write_bytes_atomically(target: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomically(target, |f| f.write_all(bytes))
}

/// This machine's host name, as file names may hold it (`.` and `/` replaced).
pub(crate) fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into a buffer we own.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    let name = if rc == 0 {
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "host".into()
    };
    name.replace(['.', '/'], "_")
}

/// Whether a process with this id is alive on this host.
pub(crate) fn process_alive(pid: i32) -> bool {
    if pid <= 0 {
        // 0 and -1 would ask about process groups, not a process.
        return true;
    }
    // SAFETY: signal 0 sends nothing; it only asks whether the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    let exists = rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
    // A zombie exists until reaped, which may be never when its parent died and the
    // machine's (or container's) init does not reap: it writes nothing any more.
    exists && !is_zombie(pid)
}

/// Whether /proc says `pid` has ended (state Z or X) and is only waiting to be reaped.
fn is_zombie(pid: i32) -> bool {
    let Ok(stat) = fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // `pid (comm) state ...`: comm may hold spaces and parentheses, so the state follows
    // the last `)`.
    stat.rfind(')')
        .and_then(|i| stat[i + 1..].split_whitespace().next())
        .is_some_and(|state| state == "Z" || state == "X")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_zombie_is_not_alive() {
        assert!(process_alive(std::process::id() as i32));
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id() as i32;
        // Not reaped yet: a zombie once it has exited.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while !is_zombie(pid) {
            assert!(std::time::Instant::now() < deadline, "`true` did not exit");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(!process_alive(pid));
        child.wait().unwrap();
        assert!(!process_alive(pid));
    }

    #[test]
    fn temporaries_are_short_unique_and_tell_their_writer() {
        let long = "é".repeat(120);
        let target = Path::new("/x").join(&long);
        let (a, b) = (temporary_path(&target), temporary_path(&target));
        assert_ne!(a, b, "two writes in one process get two temporaries");
        for t in [&a, &b] {
            let name = t.file_name().unwrap().to_str().unwrap();
            assert!(name.len() < 200, "{name}");
            assert_eq!(
                temporary_owner(name),
                Some((host_name().as_str(), std::process::id() as i32))
            );
        }
        assert_eq!(temporary_owner("run.json"), None);
        assert_eq!(temporary_owner(".run.json.tmp-1234"), None);
    }

    #[test]
    fn only_the_temporaries_of_dead_processes_on_this_host_are_swept() {
        let dir = std::env::temp_dir().join(format!("facade-atomic-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let host = host_name();
        // A pid above the kernel's pid_max can't be alive.
        let dead = dir.join(format!(".a.json{MARK}{host}.4194999.0"));
        let live = temporary_path(&dir.join("b.json"));
        let elsewhere = dir.join(format!(".c.json{MARK}otherhost.4194999.0"));
        let target = dir.join("d.json");
        for f in [&dead, &live, &elsewhere, &target] {
            fs::write(f, b"x").unwrap();
        }
        assert_eq!(sweep_stale_temporaries(&dir), 1);
        assert!(!dead.exists() && live.exists() && elsewhere.exists() && target.exists());
        write_bytes_atomically(&target, b"y").unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"y");
        let _ = fs::remove_dir_all(&dir);
    }
}
