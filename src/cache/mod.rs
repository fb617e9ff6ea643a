//! The content-addressed store: one directory per task key holding the task's outputs
//! and a manifest (key, output hashes, timings, cost, log). Entries are built in a
//! temporary directory and renamed into place, so a crash or a kill leaves either a whole
//! entry or none; an entry is re-hashed against its manifest whenever it is reused, and a
//! truncated or altered one is moved aside and rebuilt, never used.
//!
//! Layout under the cache root:
//!
//! ```text
//! entries/<key>/manifest.json    the entry's manifest
//! entries/<key>/out/...          its outputs
//! content/<content key>          early cutoff: the key of an entry with these exact inputs
//! specs/<key>.json               what `facade task run KEY` needs to run the task alone
//! tmp/                           entries being built
//! lock                           held by the run using the cache
//! ```

use crate::error::{Error, Result};
use crate::hash::{ContentHash, FileHash, TaskKey, file_hash};
use crate::plan::TaskKind;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EntryManifest {
    pub key: TaskKey,
    pub id: String,
    pub kind: TaskKind,
    /// Output files (paths relative to `out/`) and their SHA-256.
    pub outputs: BTreeMap<String, FileHash>,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub rays: u64,
    /// Peak bytes of the scene the task held (BVH and textures), where it rendered.
    pub memory_bytes: u64,
    pub log: String,
    /// Inputs as content: the key that early cutoff matches on.
    pub content_key: ContentHash,
}

impl EntryManifest {
    /// A digest of the outputs alone, what dependents' early-cutoff keys are made of.
    pub fn outputs_digest(&self) -> ContentHash {
        ContentHash(crate::hash::hash_json(&self.outputs))
    }
}

pub struct Cache {
    root: PathBuf,
}

/// An exclusive hold on a cache (flock on `lock`); released when dropped or when the
/// process dies, however it dies.
pub struct CacheLock {
    _file: fs::File,
}

/// Why an entry was not reused.
#[derive(Debug)]
pub enum Lookup {
    Hit(EntryManifest),
    Miss,
    /// The entry was there but did not match its manifest: it has been moved aside.
    Corrupt(String),
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

impl Cache {
    pub fn open(root: &Path) -> Result<Cache> {
        for sub in ["entries", "content", "specs", "tmp", "trash"] {
            let d = root.join(sub);
            fs::create_dir_all(&d).map_err(|e| {
                Error::argument(
                    "--cache",
                    format!("cannot use the cache folder {}: {e}", root.display()),
                )
            })?;
        }
        // Writable? (A read-only cache is a bad input, not a crash halfway through a run.)
        let probe = root
            .join("tmp")
            .join(format!(".probe-{}", std::process::id()));
        fs::write(&probe, b"").map_err(|e| {
            Error::argument(
                "--cache",
                format!("the cache folder {} is not writable: {e}", root.display()),
            )
        })?;
        let _ = fs::remove_file(&probe);
        Ok(Cache {
            root: root.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn lock(&self) -> Result<CacheLock> {
        use std::os::unix::io::AsRawFd;
        let path = self.root.join("lock");
        let file = fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| Error::output(&path, e))?;
        // SAFETY: flock on a file descriptor we own.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            return Err(Error::argument(
                "--cache",
                format!(
                    "another facade run is using the cache {} (it holds {}); wait for it or use another --cache",
                    self.root.display(),
                    path.display()
                ),
            ));
        }
        Ok(CacheLock { _file: file })
    }

    pub fn entry_dir(&self, key: &TaskKey) -> PathBuf {
        self.root.join("entries").join(key.hex())
    }

    /// An output of an entry.
    pub fn output(&self, key: &TaskKey, name: &str) -> PathBuf {
        self.entry_dir(key).join("out").join(name)
    }

    /// The entry for `key`, verified against its manifest.
    pub fn get(&self, key: &TaskKey) -> Lookup {
        let dir = self.entry_dir(key);
        let mpath = dir.join("manifest.json");
        if !dir.exists() {
            return Lookup::Miss;
        }
        let problem = match fs::read(&mpath)
            .ok()
            .and_then(|b| serde_json::from_slice::<EntryManifest>(&b).ok())
        {
            None => Some("its manifest is missing or unreadable".to_string()),
            Some(m) if m.key != *key => Some("its manifest names another key".to_string()),
            Some(m) => {
                let bad = m.outputs.iter().find(|(name, hash)| {
                    fs::read(dir.join("out").join(name))
                        .map(|b| file_hash(&b))
                        .ok()
                        != Some(**hash)
                });
                match bad {
                    Some((name, _)) => Some(format!(
                        "output `{name}` is missing or does not match its hash"
                    )),
                    None => return Lookup::Hit(m),
                }
            }
        };
        let why = problem.unwrap();
        let trash = self.root.join("trash").join(format!(
            "{}-{}",
            key.hex(),
            TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::rename(&dir, &trash);
        Lookup::Corrupt(why)
    }

    pub fn contains_valid(&self, key: &TaskKey) -> bool {
        matches!(self.get(key), Lookup::Hit(_))
    }

    /// A fresh temporary entry directory with an empty `out/`.
    pub fn begin(&self, key: &TaskKey) -> Result<PathBuf> {
        let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = self
            .root
            .join("tmp")
            .join(format!("{}.{}.{n}", key.hex(), std::process::id()));
        fs::create_dir_all(dir.join("out")).map_err(|e| Error::output(&dir, e))?;
        Ok(dir)
    }

    /// Hashes the outputs in `tmp/out`, writes the manifest and renames the entry into
    /// place. `manifest.outputs` is filled in here.
    pub fn commit(&self, tmp: &Path, mut manifest: EntryManifest) -> Result<EntryManifest> {
        let out = tmp.join("out");
        manifest.outputs.clear();
        let mut stack = vec![out.clone()];
        while let Some(d) = stack.pop() {
            for e in fs::read_dir(&d).map_err(|e| Error::output(&d, e))? {
                let e = e.map_err(|e| Error::output(&d, e))?;
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    let rel = p.strip_prefix(&out).unwrap().to_string_lossy().into_owned();
                    let bytes = fs::read(&p).map_err(|e| Error::output(&p, e))?;
                    manifest.outputs.insert(rel, file_hash(&bytes));
                }
            }
        }
        let json =
            serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Internal(e.to_string()))?;
        crate::atomic::write_bytes_atomically(&tmp.join("manifest.json"), &json)
            .map_err(|e| Error::output(tmp, e))?;
        let dir = self.entry_dir(&manifest.key);
        if dir.exists() {
            // Someone (an earlier attempt, a farm node) finished first with the same key.
            let _ = fs::remove_dir_all(tmp);
            return Ok(manifest);
        }
        fs::rename(tmp, &dir).map_err(|e| Error::output(&dir, e))?;
        crate::atomic::write_bytes_atomically(
            &self.root.join("content").join(manifest.content_key.hex()),
            manifest.key.hex().as_bytes(),
        )
        .map_err(|e| Error::output(&self.root, e))?;
        Ok(manifest)
    }

    /// Early cutoff: the valid entry, if any, produced from exactly these inputs.
    pub fn by_content(&self, content: &ContentHash) -> Option<EntryManifest> {
        let s = fs::read_to_string(self.root.join("content").join(content.hex())).ok()?;
        match self.get(&TaskKey::parse(s.trim())?) {
            Lookup::Hit(m) => Some(m),
            _ => None,
        }
    }

    /// Makes `key` an entry with the same outputs as `from` (hard links where possible).
    pub fn alias(&self, from: &EntryManifest, key: &TaskKey, id: &str) -> Result<EntryManifest> {
        let tmp = self.begin(key)?;
        for name in from.outputs.keys() {
            let src = self.output(&from.key, name);
            let dst = tmp.join("out").join(name);
            if let Some(p) = dst.parent() {
                fs::create_dir_all(p).map_err(|e| Error::output(p, e))?;
            }
            if fs::hard_link(&src, &dst).is_err() {
                fs::copy(&src, &dst).map_err(|e| Error::output(&dst, e))?;
            }
        }
        let m = EntryManifest {
            key: *key,
            id: id.to_string(),
            log: format!(
                "early cutoff: inputs identical to entry {}\n{}",
                from.key.short(),
                from.log
            ),
            ..from.clone()
        };
        self.commit(&tmp, m)
    }

    pub fn write_spec<T: Serialize>(&self, key: &TaskKey, spec: &T) -> Result<()> {
        let p = self.root.join("specs").join(format!("{}.json", key.hex()));
        let json = serde_json::to_vec_pretty(spec).map_err(|e| Error::Internal(e.to_string()))?;
        crate::atomic::write_bytes_atomically(&p, &json).map_err(|e| Error::output(&p, e))
    }

    pub fn read_spec<T: for<'de> Deserialize<'de>>(&self, key: &TaskKey) -> Result<T> {
        let p = self.root.join("specs").join(format!("{}.json", key.hex()));
        let b = fs::read(&p).map_err(|_| {
            Error::argument(
                "KEY",
                format!(
                    "the cache {} has no task {key} (plan or run its sequence first)",
                    self.root.display()
                ),
            )
        })?;
        serde_json::from_slice(&b).map_err(|e| Error::Internal(format!("{}: {e}", p.display())))
    }

    /// Bytes held per area of the cache.
    pub fn disk_usage(&self) -> BTreeMap<String, u64> {
        let mut out = BTreeMap::new();
        for sub in ["entries", "content", "specs", "tmp", "trash"] {
            out.insert(sub.to_string(), dir_size(&self.root.join(sub)));
        }
        out
    }

    pub fn entry_keys(&self) -> Vec<TaskKey> {
        fs::read_dir(self.root.join("entries"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter_map(|e| TaskKey::parse(&e.file_name().to_string_lossy()))
            .collect()
    }

    /// Removes every entry (and spec) not in `keep`, leftovers of interrupted runs, and
    /// the trash. Returns (entries removed, bytes freed).
    pub fn gc(&self, keep: &HashSet<TaskKey>) -> Result<(usize, u64)> {
        let before: u64 = self.disk_usage().values().sum();
        let mut removed = 0;
        for k in self.entry_keys() {
            if !keep.contains(&k) {
                fs::remove_dir_all(self.entry_dir(&k))
                    .map_err(|e| Error::output(&self.entry_dir(&k), e))?;
                let _ = fs::remove_file(self.root.join("specs").join(format!("{}.json", k.hex())));
                removed += 1;
            }
        }
        for sub in ["tmp", "trash"] {
            let d = self.root.join(sub);
            let _ = fs::remove_dir_all(&d);
            fs::create_dir_all(&d).map_err(|e| Error::output(&d, e))?;
        }
        for e in fs::read_dir(self.root.join("content"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
        {
            let target = fs::read_to_string(e.path())
                .ok()
                .and_then(|s| TaskKey::parse(s.trim()));
            if target.is_none_or(|k| !keep.contains(&k)) {
                let _ = fs::remove_file(e.path());
            }
        }
        let after: u64 = self.disk_usage().values().sum();
        Ok((removed, before.saturating_sub(after)))
    }
}

fn dir_size(p: &Path) -> u64 {
    let mut total = 0;
    let mut stack = vec![p.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
        {
            match e.metadata() {
                Ok(m) if m.is_dir() => stack.push(e.path()),
                Ok(m) => total += m.len(),
                Err(_) => {}
            }
        }
    }
    total
}
