//! The content-addressed store: one directory per task key holding the task's outputs
//! and a manifest (key, output hashes, timings, cost, log). Entries are built in a
//! temporary directory and renamed into place, so a crash or a kill leaves either a whole
//! entry or none. Looking at the cache changes nothing: [`Cache::verify`] re-hashes an
//! entry against its manifest and says what it found; whoever decides to rebuild a
//! corrupt entry moves it aside with [`Cache::quarantine`]. A rebuilt entry replaces the
//! old one in a single step ([`Cache::commit_replacing`]), so a rebuild that fails loses
//! nothing.
//!
//! Layout under the cache root (no other module knows it):
//!
//! ```text
//! entries/<key>/manifest.json    the entry's manifest
//! entries/<key>/out/...          its outputs
//! content/<content key>          early cutoff: the key of an entry with these exact inputs
//! specs/<key>.json               what `facade task run KEY` needs to run the task alone
//! scenes/<content hash>.scene    the scenes tasks render, by content ([`scenes`])
//! status/<key>.json              what the last `facade task run` of the key did, where
//! slurm/<run id>/                the job scripts and logs of a run on Slurm
//! tmp/                           entries being built
//! trash/                         quarantined and replaced entries (emptied by `cache gc`)
//! lock                           held by the run using the cache
//! ```

mod scenes;

pub(crate) use crate::atomic::host_name;
use crate::atomic::process_alive;
use crate::error::{Culprit, IoContext, IoError, IoOp};
use crate::hash::{ContentHash, FileHash, TaskKey, file_hash};
use crate::plan::TaskKind;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why the cache could not do what was asked.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// The cache folder can't be created or written (it is the user's to choose).
    #[error("cannot use the cache folder {}: {source}", root.display())]
    Unusable {
        root: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Another run holds the cache's lock.
    #[error(
        "another facade run is using the cache {} (it holds {}); wait for it or use another cache folder",
        root.display(),
        lock.display()
    )]
    Busy { root: PathBuf, lock: PathBuf },
    /// No task with this key was planned into the cache.
    #[error("the cache {} has no task {key}; plan or run its sequence first", root.display())]
    NoSpec { key: TaskKey, root: PathBuf },
    /// A task's spec is in the cache but is not whole (the run of its sequence writes it
    /// again).
    #[error("the task spec {} is damaged: {reason}", path.display())]
    BadSpec { path: PathBuf, reason: String },
    /// A task renders a scene the cache does not hold.
    #[error(
        "the cache {} has no scene {}: run the sequence (or export it) from a machine that has its files first",
        root.display(),
        hash.short()
    )]
    NoScene { hash: ContentHash, root: PathBuf },
    /// A stored scene is damaged (the next run of its sequence stores it again).
    #[error("the stored scene {} is corrupt: {reason}; run its sequence again", path.display())]
    CorruptScene { path: PathBuf, reason: String },
    /// There is no entry for a key whose outputs were asked for.
    #[error("the cache {} has no entry {}", root.display(), key.short())]
    NoEntry { key: TaskKey, root: PathBuf },
    /// An entry does not match its manifest, or changed while it was read.
    #[error("the cache entry {} is corrupt: {reason}", key.short())]
    Corrupt { key: TaskKey, reason: String },
    /// Reading, writing or renaming inside the cache failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

impl CacheError {
    pub(crate) fn culprit(&self) -> Culprit {
        match self {
            // The user named the folder or the key.
            CacheError::Unusable { .. } | CacheError::NoSpec { .. } => Culprit::Input,
            CacheError::Busy { .. } => Culprit::Busy,
            CacheError::BadSpec { .. }
            | CacheError::NoScene { .. }
            | CacheError::CorruptScene { .. }
            | CacheError::NoEntry { .. }
            | CacheError::Corrupt { .. }
            | CacheError::Io(_) => Culprit::Machine,
        }
    }
}

type Result<T, E = CacheError> = std::result::Result<T, E>;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct EntryManifest {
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
    /// A measurement render's CPU time split into fixed and per-sample parts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub render_cost: Option<crate::render::RenderCost>,
    /// Inputs as content: the key that early cutoff matches on.
    pub content_key: ContentHash,
}

impl EntryManifest {
    /// A digest of the outputs alone, what dependents' early-cutoff keys are made of.
    pub(crate) fn outputs_digest(&self) -> ContentHash {
        ContentHash(crate::hash::hash_json(&self.outputs))
    }
}

/// A task run alone (`facade task run`), as it records itself in `status/<key>.json`:
/// liveness and errors for the executor that started it. The entry, not this, says
/// whether the task's result exists.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TaskStatus {
    pub state: TaskState,
    /// The machine: a Slurm node's name where the task ran in a Slurm job.
    pub host: String,
    /// The Slurm job, if it ran in one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job: Option<String>,
    pub pid: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum TaskState {
    Running,
    Done,
    Failed,
}

#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

/// An exclusive hold on a cache (flock on `lock`); released when dropped or when the
/// process dies, however it dies.
pub struct CacheLock {
    _file: fs::File,
}

/// What [`Cache::verify`] found for a key.
#[derive(Debug)]
pub(crate) enum Verification {
    /// The entry is whole: every output matches its manifest.
    Verified(EntryManifest),
    /// There is no entry.
    Missing,
    /// The entry is there but does not match its manifest (why); it is left in place.
    Corrupt(String),
    /// The entry could not be read (permissions, too many open files, a failing disk):
    /// nothing is known about it, so it must be neither used nor moved aside.
    Unreadable(IoError),
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

impl Cache {
    pub fn open(root: &Path) -> Result<Cache> {
        let unusable = |source| CacheError::Unusable {
            root: root.to_path_buf(),
            source,
        };
        for sub in [
            "entries", "content", "specs", "scenes", "status", "tmp", "trash",
        ] {
            fs::create_dir_all(root.join(sub)).map_err(unusable)?;
        }
        // Writable? (A read-only cache is a bad input, not a crash halfway through a run.)
        // Named as an entry in the making is, so that a sweep removes it if a kill
        // leaves it.
        let probe = root.join("tmp").join(format!(
            "probe.{}.{}.{}",
            host_name(),
            std::process::id(),
            TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::write(&probe, b"").map_err(unusable)?;
        let _ = fs::remove_file(&probe);
        Ok(Cache {
            root: root.to_path_buf(),
        })
    }

    pub fn lock(&self) -> Result<CacheLock> {
        let path = self.root.join("lock");
        match try_lock(&path).io(IoOp::Lock, &path)? {
            Some(file) => Ok(CacheLock { _file: file }),
            None => Err(CacheError::Busy {
                root: self.root.clone(),
                lock: path,
            }),
        }
    }

    /// The cache's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The same cache named by an absolute path (for processes started elsewhere).
    pub(crate) fn absolute(&self) -> Cache {
        Cache {
            root: std::path::absolute(&self.root).unwrap_or_else(|_| self.root.clone()),
        }
    }

    /// A folder of the cache for a farm executor's own files (job scripts and logs).
    pub(crate) fn farm_dir(&self, engine: &str, run: &str) -> PathBuf {
        self.root.join(engine).join(run)
    }

    /// Records what a task run alone is doing (the farm executors read it).
    pub(crate) fn write_status(&self, key: &TaskKey, status: &TaskStatus) -> Result<()> {
        let p = self.root.join("status").join(format!("{}.json", key.hex()));
        let json = serde_json::to_vec_pretty(status).expect("a status serialises");
        crate::atomic::write_bytes_atomically(&p, &json).io(IoOp::Write, &p)?;
        Ok(())
    }

    /// What the last `facade task run` of `key` recorded, if it recorded anything.
    pub(crate) fn read_status(&self, key: &TaskKey) -> Option<TaskStatus> {
        let p = self.root.join("status").join(format!("{}.json", key.hex()));
        serde_json::from_slice(&fs::read(p).ok()?).ok()
    }

    /// Where an entry lives (for inspection; reading and writing go through the methods).
    pub fn entry_dir(&self, key: &TaskKey) -> PathBuf {
        self.root.join("entries").join(key.hex())
    }

    /// An entry's manifest (a task's log, for people to read).
    pub(crate) fn manifest_path(&self, key: &TaskKey) -> PathBuf {
        self.entry_dir(key).join("manifest.json")
    }

    /// An output of an entry.
    pub fn output(&self, key: &TaskKey, name: &str) -> PathBuf {
        self.entry_dir(key).join("out").join(name)
    }

    /// Whether an entry for `key` is there (its manifest is), without verifying it.
    pub fn contains(&self, key: &TaskKey) -> bool {
        self.manifest_path(key).exists()
    }

    /// Whether an entry for `key` is there and whole.
    pub fn contains_valid(&self, key: &TaskKey) -> bool {
        matches!(self.verify(key), Verification::Verified(_))
    }

    /// The entry for `key`, re-hashed against its manifest. Changes nothing.
    pub(crate) fn verify(&self, key: &TaskKey) -> Verification {
        let dir = self.entry_dir(key);
        if !dir.exists() {
            return Verification::Missing;
        }
        // A file that is not there means a torn or altered entry; any other failure to
        // read says nothing about the entry.
        let read = |p: &Path| match fs::read(p) {
            Ok(b) => Ok(Some(b)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(IoError::new(IoOp::Read, p, e)),
        };
        let mpath = dir.join("manifest.json");
        let m = match read(&mpath) {
            Err(e) => return Verification::Unreadable(e),
            Ok(None) => return Verification::Corrupt("its manifest is missing".into()),
            Ok(Some(b)) => match unsealed_json::<EntryManifest>(&b) {
                Ok(m) => m,
                Err(why) => return Verification::Corrupt(format!("its manifest {why}")),
            },
        };
        if m.key != *key {
            return Verification::Corrupt("its manifest names another key".into());
        }
        for (name, hash) in &m.outputs {
            match read(&dir.join("out").join(name)) {
                Err(e) => return Verification::Unreadable(e),
                Ok(None) => return Verification::Corrupt(format!("output `{name}` is missing")),
                Ok(Some(b)) if file_hash(&b) != *hash => {
                    return Verification::Corrupt(format!(
                        "output `{name}` does not match its hash"
                    ));
                }
                Ok(Some(_)) => {}
            }
        }
        // Nothing but the manifest's outputs: a file dropped in later is an alteration too.
        match output_files(&dir.join("out")) {
            Err(e) => return Verification::Unreadable(e),
            Ok(files) => {
                if let Some((rel, _)) = files.iter().find(|(rel, _)| !m.outputs.contains_key(rel)) {
                    return Verification::Corrupt(format!("`{rel}` is not one of its outputs"));
                }
            }
        }
        Verification::Verified(m)
    }

    /// Moves the entry for `key` (a corrupt one, about to be rebuilt) to `trash/`, with
    /// `reason` beside it. Nothing to move is not an error.
    pub(crate) fn quarantine(&self, key: &TaskKey, reason: &str) -> Result<()> {
        let dir = self.entry_dir(key);
        if !dir.exists() {
            return Ok(());
        }
        let aside = self.trash_slot(key, "corrupt");
        fs::rename(&dir, &aside).io(IoOp::Rename, &dir)?;
        let mut note = aside.into_os_string();
        note.push(".reason.txt");
        let _ = fs::write(note, format!("{reason}\n"));
        Ok(())
    }

    /// A fresh name under `trash/` for an entry of `key`.
    fn trash_slot(&self, key: &TaskKey, why: &str) -> PathBuf {
        self.root.join("trash").join(format!(
            "{}-{why}-{}.{}",
            key.hex(),
            std::process::id(),
            TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ))
    }

    /// Copies the outputs of the entry for `key` into `dir` (each written to a temporary
    /// name and renamed), checking every byte against the manifest as it goes. Fails,
    /// without changing the cache, if the entry is missing or corrupt.
    pub(crate) fn copy_outputs_to(&self, key: &TaskKey, dir: &Path) -> Result<EntryManifest> {
        let m = match self.verify(key) {
            Verification::Verified(m) => m,
            Verification::Missing => {
                return Err(CacheError::NoEntry {
                    key: *key,
                    root: self.root.clone(),
                });
            }
            Verification::Corrupt(reason) => {
                return Err(CacheError::Corrupt { key: *key, reason });
            }
            Verification::Unreadable(e) => return Err(e.into()),
        };
        for (name, hash) in &m.outputs {
            let src = self.output(key, name);
            let bytes = fs::read(&src).io(IoOp::Read, &src)?;
            if file_hash(&bytes) != *hash {
                return Err(CacheError::Corrupt {
                    key: *key,
                    reason: format!("output `{name}` changed while it was copied"),
                });
            }
            let dst = dir.join(name);
            if let Some(parent) = dst.parent() {
                fs::create_dir_all(parent).io(IoOp::Create, parent)?;
            }
            crate::atomic::write_bytes_atomically(&dst, &bytes).io(IoOp::Write, &dst)?;
        }
        Ok(m)
    }

    /// A fresh temporary entry directory with an empty `out/`.
    pub(crate) fn begin(&self, key: &TaskKey) -> Result<PathBuf> {
        let n = TMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        // Named by host and process, so that a later run can tell the leftovers of a dead
        // process on this host from the work of a live one anywhere (a shared cache).
        let dir = self.root.join("tmp").join(format!(
            "{}.{}.{}.{n}",
            key.hex(),
            host_name(),
            std::process::id()
        ));
        let out = dir.join("out");
        fs::create_dir_all(&out).io(IoOp::Create, &out)?;
        Ok(dir)
    }

    /// Removes what processes of this host that are no longer alive left behind: their
    /// entries in the making (and write probes) in `tmp/`, and the temporaries of their
    /// interrupted writes in `specs/`, `status/`, `content/` and `scenes/`; returns how
    /// many. Work of live processes, and of other hosts sharing the cache, is left alone.
    pub(crate) fn sweep_stale_tmp(&self) -> usize {
        let host = host_name();
        let mut removed = 0;
        for e in fs::read_dir(self.root.join("tmp"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
        {
            let name = e.file_name().to_string_lossy().into_owned();
            let mut parts = name.rsplitn(4, '.');
            let (_n, pid, h) = (parts.next(), parts.next(), parts.next());
            let Some(pid) = pid.and_then(|p| p.parse::<i32>().ok()) else {
                continue;
            };
            if h != Some(host.as_str()) || process_alive(pid) {
                continue;
            }
            let p = e.path();
            let gone = match e.file_type() {
                Ok(t) if t.is_dir() => fs::remove_dir_all(&p),
                _ => fs::remove_file(&p),
            };
            if gone.is_ok() {
                removed += 1;
            }
        }
        for area in ["specs", "status", "content", "scenes"] {
            removed += crate::atomic::sweep_stale_temporaries(&self.root.join(area));
        }
        removed
    }

    /// Hashes the outputs in `tmp/out` into `manifest.outputs` and writes the manifest.
    fn seal(&self, tmp: &Path, manifest: &mut EntryManifest) -> Result<()> {
        manifest.outputs.clear();
        for (rel, p) in output_files(&tmp.join("out"))? {
            let bytes = fs::read(&p).io(IoOp::Read, &p)?;
            manifest.outputs.insert(rel, file_hash(&bytes));
        }
        let json = sealed_json(&manifest);
        let mpath = tmp.join("manifest.json");
        crate::atomic::write_bytes_atomically(&mpath, &json).io(IoOp::Write, &mpath)?;
        Ok(())
    }

    /// Points early cutoff's index (`content/<content key>`) at the entry `manifest`
    /// describes. Called twice around the rename that puts the entry in place: `before`,
    /// it only fills a pointer that is missing or names no entry (so that no kill between
    /// the rename and the pointer leaves an entry the index can't find; a pointer to an
    /// entry that never came is harmless, lookups verify what they find); after, it moves
    /// a pointer that names another entry to this one.
    fn point_content_key(&self, manifest: &EntryManifest, before: bool) -> Result<()> {
        let p = self.root.join("content").join(manifest.content_key.hex());
        let named = fs::read_to_string(&p)
            .ok()
            .and_then(|s| TaskKey::parse(s.trim()));
        let keep = match named {
            Some(k) if k == manifest.key => true,
            Some(k) => before && self.contains(&k),
            None => false,
        };
        if !keep {
            crate::atomic::write_bytes_atomically(&p, manifest.key.hex().as_bytes())
                .io(IoOp::Write, &p)?;
        }
        Ok(())
    }

    /// Hashes the outputs in `tmp/out`, writes the manifest and renames the entry into
    /// place. `manifest.outputs` is filled in here. If a whole entry for the key is there
    /// already (an earlier attempt, a farm node finished first), it is kept, `tmp` is
    /// discarded and the kept entry's manifest returned; one that is not whole is
    /// replaced as by [`Cache::commit_replacing`].
    pub(crate) fn commit(&self, tmp: &Path, mut manifest: EntryManifest) -> Result<EntryManifest> {
        let dir = self.entry_dir(&manifest.key);
        if dir.exists() {
            match self.verify(&manifest.key) {
                Verification::Verified(kept) => {
                    let _ = fs::remove_dir_all(tmp);
                    return Ok(kept);
                }
                Verification::Unreadable(e) => return Err(e.into()),
                Verification::Missing | Verification::Corrupt(_) => {
                    return self.commit_replacing(tmp, manifest);
                }
            }
        }
        self.seal(tmp, &mut manifest)?;
        self.point_content_key(&manifest, true)?;
        if let Err(e) = fs::rename(tmp, &dir) {
            // Another writer may have renamed its entry in between (the same key, so the
            // same bytes): keep it if it is whole.
            if let Verification::Verified(kept) = self.verify(&manifest.key) {
                let _ = fs::remove_dir_all(tmp);
                return Ok(kept);
            }
            return Err(IoError::new(IoOp::Rename, tmp, e).into());
        }
        self.point_content_key(&manifest, false)?;
        Ok(manifest)
    }

    /// As [`Cache::commit`], but the new entry replaces one already there: the two are
    /// exchanged in one step (renameat2 RENAME_EXCHANGE), and only then is the old one
    /// moved to `trash/`. At every moment the key has a whole entry, old or new.
    pub(crate) fn commit_replacing(
        &self,
        tmp: &Path,
        mut manifest: EntryManifest,
    ) -> Result<EntryManifest> {
        self.seal(tmp, &mut manifest)?;
        self.point_content_key(&manifest, true)?;
        let dir = self.entry_dir(&manifest.key);
        if !dir.exists() {
            fs::rename(tmp, &dir).io(IoOp::Rename, tmp)?;
        } else if exchange(tmp, &dir).is_ok() {
            // `tmp` now holds the old entry.
            let aside = self.trash_slot(&manifest.key, "replaced");
            if fs::rename(tmp, &aside).is_err() {
                let _ = fs::remove_dir_all(tmp);
            }
        } else {
            // No atomic exchange on this file system: the old entry steps aside, the new
            // one takes its place, and the old one comes back if that fails.
            let aside = self.trash_slot(&manifest.key, "replaced");
            fs::rename(&dir, &aside).io(IoOp::Rename, &dir)?;
            if let Err(e) = fs::rename(tmp, &dir) {
                let _ = fs::rename(&aside, &dir);
                return Err(IoError::new(IoOp::Rename, tmp, e).into());
            }
        }
        self.point_content_key(&manifest, false)?;
        Ok(manifest)
    }

    /// Early cutoff: the valid entry, if any, produced from exactly these inputs.
    pub(crate) fn by_content(&self, content: &ContentHash) -> Option<EntryManifest> {
        let s = fs::read_to_string(self.root.join("content").join(content.hex())).ok()?;
        match self.verify(&TaskKey::parse(s.trim())?) {
            // A damaged pointer that names another whole entry must not lend its outputs.
            Verification::Verified(m) if m.content_key == *content => Some(m),
            _ => None,
        }
    }

    /// Makes `key` an entry with the same outputs as `from` (hard links where possible).
    pub(crate) fn alias(
        &self,
        from: &EntryManifest,
        key: &TaskKey,
        id: &str,
    ) -> Result<EntryManifest> {
        let tmp = self.begin(key)?;
        let copied = (|| -> Result<()> {
            for name in from.outputs.keys() {
                let src = self.output(&from.key, name);
                let dst = tmp.join("out").join(name);
                if let Some(p) = dst.parent() {
                    fs::create_dir_all(p).io(IoOp::Create, p)?;
                }
                if fs::hard_link(&src, &dst).is_err() {
                    // Copied by hand, so a read failure says read and a changed output is seen.
                    let bytes = fs::read(&src).io(IoOp::Read, &src)?;
                    if Some(&file_hash(&bytes)) != from.outputs.get(name) {
                        return Err(CacheError::Corrupt {
                            key: from.key,
                            reason: format!("output `{name}` changed while it was copied"),
                        });
                    }
                    fs::write(&dst, &bytes).io(IoOp::Write, &dst)?;
                }
            }
            Ok(())
        })();
        if let Err(e) = copied {
            let _ = fs::remove_dir_all(&tmp);
            return Err(e);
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

    /// Writes the spec of the task `key`.
    ///
    /// # Panics
    /// If `spec` does not serialise to JSON (a map with keys that aren't strings): the
    /// spec types are the program's, so that is a bug, not something to report.
    pub(crate) fn write_spec<T: Serialize>(&self, key: &TaskKey, spec: &T) -> Result<()> {
        let p = self.root.join("specs").join(format!("{}.json", key.hex()));
        crate::atomic::write_bytes_atomically(&p, &sealed_json(spec)).io(IoOp::Write, &p)?;
        Ok(())
    }

    /// The spec of the task `key`, checked to be whole (its checksum) and to be that
    /// task's: a damaged spec is an error, never a task that runs with other parameters.
    pub(crate) fn read_spec<T: for<'de> Deserialize<'de>>(&self, key: &TaskKey) -> Result<T> {
        let p = self.root.join("specs").join(format!("{}.json", key.hex()));
        let b = fs::read(&p).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => CacheError::NoSpec {
                key: *key,
                root: self.root.clone(),
            },
            _ => IoError::new(IoOp::Read, &p, e).into(),
        })?;
        let bad = |reason: String| CacheError::BadSpec {
            path: p.clone(),
            reason,
        };
        let named: Named = unsealed_json(&b).map_err(|why| bad(format!("it {why}")))?;
        if named.key != *key {
            return Err(bad(format!(
                "it is the spec of another task ({})",
                named.key.short()
            )));
        }
        unsealed_json(&b).map_err(|why| bad(format!("it {why}")))
    }

    /// Every spec in the cache that reads as a `T` (what ran before, to explain rebuilds).
    pub(crate) fn specs<T: for<'de> Deserialize<'de>>(&self) -> Vec<T> {
        fs::read_dir(self.root.join("specs"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter_map(|e| unsealed_json(&fs::read(e.path()).ok()?).ok())
            .collect()
    }

    /// Bytes held per area of the cache.
    pub(crate) fn disk_usage(&self) -> BTreeMap<String, u64> {
        let mut out = BTreeMap::new();
        for sub in [
            "entries", "content", "specs", "scenes", "status", "tmp", "trash",
        ] {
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

    /// Removes every entry (and its spec and status) not in `keep`, every stored scene
    /// not in `keep_scenes`, leftovers of interrupted runs, past runs' Slurm job files,
    /// and the trash. Returns (entries
    /// removed, bytes freed).
    pub(crate) fn gc(
        &self,
        keep: &HashSet<TaskKey>,
        keep_scenes: &HashSet<ContentHash>,
    ) -> Result<(usize, u64)> {
        let before: u64 = self.disk_usage().values().sum();
        for h in self.scene_hashes() {
            if !keep_scenes.contains(&h) {
                self.remove_scene(&h);
            }
        }
        let mut removed = 0;
        for k in self.entry_keys() {
            if !keep.contains(&k) {
                let dir = self.entry_dir(&k);
                fs::remove_dir_all(&dir).io(IoOp::Remove, &dir)?;
                for area in ["specs", "status"] {
                    let _ = fs::remove_file(self.root.join(area).join(format!("{}.json", k.hex())));
                }
                removed += 1;
            }
        }
        for sub in ["tmp", "trash"] {
            let d = self.root.join(sub);
            let _ = fs::remove_dir_all(&d);
            fs::create_dir_all(&d).io(IoOp::Create, &d)?;
        }
        // Past runs' job scripts and logs (no run is using the cache: gc holds its lock).
        let _ = fs::remove_dir_all(self.root.join("slurm"));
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

/// Swaps two paths in one step (Linux renameat2 with RENAME_EXCHANGE).
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        CString::new(p.as_os_str().as_bytes())
            .map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))
    };
    let (ca, cb) = (c(a)?, c(b)?);
    // SAFETY: two valid NUL-terminated paths, relative to the working directory.
    let rc = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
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

/// Every file under an entry's `out/`: its path relative to `out/` (the manifest's name
/// for it) and its full path. Listing uses the directory entries' own types (no stat).
fn output_files(out: &Path) -> std::result::Result<Vec<(String, PathBuf)>, IoError> {
    let mut files = Vec::new();
    let mut stack = vec![out.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).io(IoOp::List, &d)? {
            let e = e.io(IoOp::List, &d)?;
            let p = e.path();
            if e.file_type().io(IoOp::List, &p)?.is_dir() {
                stack.push(p);
            } else {
                let rel = p
                    .strip_prefix(out)
                    .unwrap_or(&p)
                    .to_string_lossy()
                    .into_owned();
                files.push((rel, p));
            }
        }
    }
    Ok(files)
}

/// An exclusive, non-blocking flock on `path` (created if need be): the open file holds
/// it, or `None` if another process does. The kernel releases it when the file is closed
/// or its process dies, however it dies.
pub(crate) fn try_lock(path: &Path) -> std::io::Result<Option<fs::File>> {
    use std::os::unix::io::AsRawFd;
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)?;
    // SAFETY: flock on a file descriptor we own.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc == 0 {
        return Ok(Some(file));
    }
    let e = std::io::Error::last_os_error();
    if e.kind() == std::io::ErrorKind::WouldBlock {
        Ok(None)
    } else {
        Err(e)
    }
}

/// How a JSON file of the cache (a manifest, a spec) ends: its last field is the SHA-256
/// of the rest, so that any change to its bytes is seen, even one that leaves valid JSON
/// with another figure in it.
const SEAL: &[u8] = b",\n  \"sha256\": \"";
const SEAL_END: &[u8] = b"\"\n}";

/// `value` as pretty JSON sealed with its checksum (see [`unsealed_json`]).
///
/// # Panics
/// If `value` does not serialise to a JSON object with at least one field (the cache's
/// types are the program's, so that is a bug).
fn sealed_json<T: Serialize>(value: &T) -> Vec<u8> {
    let body = serde_json::to_vec_pretty(value)
        .expect("cache files serialise: their maps have string keys");
    let open = body
        .strip_suffix(b"\n}")
        .expect("cache files are JSON objects with fields");
    let digest = ContentHash(crate::hash::sha256(&body)).hex();
    let mut out = Vec::with_capacity(body.len() + SEAL.len() + 64 + SEAL_END.len());
    out.extend_from_slice(open);
    out.extend_from_slice(SEAL);
    out.extend_from_slice(digest.as_bytes());
    out.extend_from_slice(SEAL_END);
    out
}

/// Reads what [`sealed_json`] wrote, refusing it (and saying why, as "it ...") unless its
/// bytes are exactly those sealed.
fn unsealed_json<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> std::result::Result<T, String> {
    let tail = SEAL.len() + 64 + SEAL_END.len();
    let sealed = bytes.len() >= tail
        && bytes.ends_with(SEAL_END)
        && bytes[bytes.len() - tail..].starts_with(SEAL);
    if !sealed {
        return Err("has no checksum at its end (it was cut short, or altered)".into());
    }
    let open = &bytes[..bytes.len() - tail];
    let digest = &bytes[bytes.len() - 64 - SEAL_END.len()..bytes.len() - SEAL_END.len()];
    let mut body = Vec::with_capacity(open.len() + 2);
    body.extend_from_slice(open);
    body.extend_from_slice(b"\n}");
    if ContentHash(crate::hash::sha256(&body)).hex().as_bytes() != digest {
        return Err("does not match its checksum".into());
    }
    serde_json::from_slice(&body).map_err(|e| format!("does not read: {e}"))
}

/// The key a spec names, whatever else it holds.
#[derive(Deserialize)]
struct Named {
    key: TaskKey,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_cache(name: &str) -> Cache {
        let dir = std::env::temp_dir().join(format!("facade-cache-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        Cache::open(&dir).unwrap()
    }

    fn manifest(key: TaskKey) -> EntryManifest {
        EntryManifest {
            key,
            id: "t".into(),
            kind: TaskKind::Report,
            outputs: BTreeMap::new(),
            wall_seconds: 0.0,
            cpu_seconds: 0.0,
            rays: 0,
            memory_bytes: 0,
            log: String::new(),
            render_cost: None,
            content_key: ContentHash([7; 32]),
        }
    }

    fn entry(c: &Cache, key: TaskKey, text: &str, replace: bool) -> EntryManifest {
        let tmp = c.begin(&key).unwrap();
        fs::write(tmp.join("out/a.txt"), text).unwrap();
        if replace {
            c.commit_replacing(&tmp, manifest(key)).unwrap()
        } else {
            c.commit(&tmp, manifest(key)).unwrap()
        }
    }

    fn trash_len(c: &Cache) -> usize {
        fs::read_dir(c.root.as_path().join("trash"))
            .unwrap()
            .count()
    }

    #[test]
    fn a_second_lock_finds_the_cache_busy_and_says_so_without_a_flag() {
        let c = temp_cache("busy");
        let held = c.lock().unwrap();
        let e = match c.lock() {
            Err(e) => e,
            Ok(_) => panic!("a second lock on a locked cache succeeded"),
        };
        let CacheError::Busy { root, lock } = &e else {
            panic!("expected Busy, got {e:?}");
        };
        assert_eq!(
            (root.as_path(), lock.as_path()),
            (c.root.as_path(), &*c.root.as_path().join("lock"))
        );
        let message = e.to_string();
        assert!(
            message.contains("another facade run is using the cache")
                && message.contains(&c.root.as_path().join("lock").display().to_string()),
            "{message}"
        );
        assert!(
            !message.contains("--"),
            "library messages name no flag: {message}"
        );
        assert_eq!(e.culprit(), Culprit::Busy);
        drop(held);
        c.lock().expect("the lock is free once dropped");
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn verify_changes_nothing_and_quarantine_moves_the_entry_aside() {
        let c = temp_cache("verify");
        let key = TaskKey([1; 32]);
        assert!(matches!(c.verify(&key), Verification::Missing));
        entry(&c, key, "hello", false);
        assert!(matches!(c.verify(&key), Verification::Verified(_)));
        fs::write(c.output(&key, "a.txt"), "hellO").unwrap();
        for _ in 0..2 {
            assert!(matches!(c.verify(&key), Verification::Corrupt(_)));
        }
        assert!(c.contains(&key) && !c.contains_valid(&key));
        assert_eq!(trash_len(&c), 0, "looking moves nothing");
        c.quarantine(&key, "test").unwrap();
        assert!(matches!(c.verify(&key), Verification::Missing));
        assert!(trash_len(&c) >= 1);
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn a_replacing_commit_swaps_in_the_new_entry_and_retires_the_old() {
        let c = temp_cache("replace");
        let key = TaskKey([2; 32]);
        entry(&c, key, "old", false);
        // A plain commit keeps what is there.
        entry(&c, key, "other", false);
        assert_eq!(fs::read_to_string(c.output(&key, "a.txt")).unwrap(), "old");
        let m = entry(&c, key, "new", true);
        assert_eq!(fs::read_to_string(c.output(&key, "a.txt")).unwrap(), "new");
        assert!(c.contains_valid(&key));
        assert_eq!(m.outputs["a.txt"], file_hash(b"new"));
        assert_eq!(trash_len(&c), 1, "the old entry is in the trash");
        let copy = c.root.as_path().join("copy");
        c.copy_outputs_to(&key, &copy).unwrap();
        assert_eq!(fs::read_to_string(copy.join("a.txt")).unwrap(), "new");
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn commit_keeps_a_whole_entry_and_replaces_a_corrupt_one() {
        let c = temp_cache("commit");
        let key = TaskKey([3; 32]);
        let first = entry(&c, key, "first", false);
        // A second build of the same key (another attempt, another host) keeps the entry
        // there and says so by returning its manifest, not the discarded one's.
        let second = entry(&c, key, "second", false);
        assert_eq!(second.outputs, first.outputs);
        assert_eq!(
            fs::read_to_string(c.output(&key, "a.txt")).unwrap(),
            "first"
        );
        // A corrupt entry is not kept: the new build replaces it, whole.
        fs::write(c.output(&key, "a.txt"), "torn").unwrap();
        let third = entry(&c, key, "third", false);
        assert!(matches!(c.verify(&key), Verification::Verified(m) if m.outputs == third.outputs));
        assert_eq!(
            fs::read_to_string(c.output(&key, "a.txt")).unwrap(),
            "third"
        );
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn an_entry_that_cannot_be_read_is_neither_used_nor_called_corrupt() {
        let c = temp_cache("unreadable");
        let key = TaskKey([4; 32]);
        entry(&c, key, "x", false);
        // Reading a directory fails with an error other than "not found", as a denied
        // permission or a failing disk would (root reads through permissions).
        let out = c.output(&key, "a.txt");
        fs::remove_file(&out).unwrap();
        fs::create_dir(&out).unwrap();
        assert!(matches!(c.verify(&key), Verification::Unreadable(_)));
        fs::remove_dir(&out).unwrap();
        assert!(matches!(c.verify(&key), Verification::Corrupt(why) if why.contains("missing")));
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn stale_tmp_folders_of_dead_processes_on_this_host_are_swept_and_others_kept() {
        let c = temp_cache("sweep");
        let live = c.begin(&TaskKey([5; 32])).unwrap();
        let tmp = c.root.as_path().join("tmp");
        // A pid that can't be alive (above the kernel's pid_max), on this host and another.
        let dead = tmp.join(format!(
            "{}.{}.4194999.0",
            TaskKey([6; 32]).hex(),
            host_name()
        ));
        let elsewhere = tmp.join(format!("{}.otherhost.4194999.0", TaskKey([7; 32]).hex()));
        for d in [&dead, &elsewhere] {
            fs::create_dir_all(d.join("out")).unwrap();
        }
        assert_eq!(c.sweep_stale_tmp(), 1);
        assert!(!dead.exists() && elsewhere.exists() && live.exists());
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn a_manifest_that_still_reads_but_changed_is_corrupt() {
        let c = temp_cache("sealed");
        let key = TaskKey([9; 32]);
        entry(&c, key, "x", false);
        let path = c.manifest_path(&key);
        let good = fs::read(&path).unwrap();
        let text = String::from_utf8(good.clone()).unwrap();
        for (what, changed) in [
            ("a figure", text.replacen("\"rays\": 0", "\"rays\": 7", 1)),
            ("whitespace", text.replacen("  ", " \t", 1)),
            (
                "its checksum",
                text.replacen("\"sha256\": \"", "\"sha256\": \"0", 1),
            ),
            ("cut short", text[..text.len() - 3].to_string()),
        ] {
            assert_ne!(changed, text, "{what}");
            fs::write(&path, &changed).unwrap();
            assert!(
                matches!(c.verify(&key), Verification::Corrupt(why) if why.contains("manifest")),
                "{what}"
            );
        }
        fs::write(&path, &good).unwrap();
        assert!(matches!(c.verify(&key), Verification::Verified(_)));
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn a_spec_is_read_only_whole_and_under_its_own_key() {
        let c = temp_cache("spec");
        let (a, b) = (TaskKey([10; 32]), TaskKey([11; 32]));
        let spec = |k: TaskKey| serde_json::json!({ "key": k, "n": 1.5 });
        c.write_spec(&a, &spec(a)).unwrap();
        c.write_spec(&b, &spec(b)).unwrap();
        let read = |k: &TaskKey| c.read_spec::<serde_json::Value>(k);
        assert_eq!(read(&a).unwrap(), spec(a));
        let pa = c
            .root
            .as_path()
            .join("specs")
            .join(format!("{}.json", a.hex()));
        let good = fs::read_to_string(&pa).unwrap();
        fs::write(&pa, good.replace("1.5", "2.5")).unwrap();
        assert!(
            matches!(read(&a), Err(CacheError::BadSpec { reason, .. }) if reason.contains("checksum"))
        );
        // Another task's spec under this key's name.
        let pb = c
            .root
            .as_path()
            .join("specs")
            .join(format!("{}.json", b.hex()));
        fs::copy(&pb, &pa).unwrap();
        assert!(
            matches!(read(&a), Err(CacheError::BadSpec { reason, .. }) if reason.contains("another"))
        );
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn early_cutoff_lends_only_an_entry_with_the_asked_content() {
        let c = temp_cache("content");
        let (a, b) = (TaskKey([12; 32]), TaskKey([13; 32]));
        let m = entry(&c, a, "a", false);
        assert_eq!(c.by_content(&m.content_key).map(|m| m.key), Some(a));
        // b's entry has another content key; a pointer damaged to name it lends nothing.
        let tmp = c.begin(&b).unwrap();
        fs::write(tmp.join("out/a.txt"), "b").unwrap();
        let other = ContentHash([8; 32]);
        c.commit(
            &tmp,
            EntryManifest {
                content_key: other,
                ..manifest(b)
            },
        )
        .unwrap();
        let pointer = c.root.as_path().join("content").join(m.content_key.hex());
        fs::write(&pointer, b.hex()).unwrap();
        assert!(c.by_content(&m.content_key).is_none());
        assert_eq!(c.by_content(&other).map(|m| m.key), Some(b));
        let _ = fs::remove_dir_all(c.root.as_path());
    }

    #[test]
    fn a_sweep_removes_dead_writers_probes_and_temporaries_too() {
        let c = temp_cache("sweep-files");
        let root = c.root.as_path().to_path_buf();
        let probe = root.join(format!("tmp/probe.{}.4194999.3", host_name()));
        let spec = root.join(format!(
            "specs/.{}.json.tmp-{}.4194999.0",
            TaskKey([14; 32]).hex(),
            host_name()
        ));
        let live = crate::atomic::temporary_path(&root.join("content/x"));
        for f in [&probe, &spec, &live] {
            fs::write(f, b"").unwrap();
        }
        assert_eq!(c.sweep_stale_tmp(), 2);
        assert!(!probe.exists() && !spec.exists() && live.exists());
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_file_dropped_into_an_entry_makes_it_corrupt() {
        let c = temp_cache("extra");
        let key = TaskKey([8; 32]);
        entry(&c, key, "x", false);
        fs::write(c.entry_dir(&key).join("out/extra.txt"), "?").unwrap();
        assert!(matches!(c.verify(&key), Verification::Corrupt(why) if why.contains("extra.txt")));
        let _ = fs::remove_dir_all(c.root.as_path());
    }
}
