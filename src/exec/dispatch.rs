//! The dispatcher: the one owner of a run's state, for every executor. It keeps a ready
//! queue (a task enters it when its last upstream task settles, so each settling costs
//! its dependents, not a scan of the plan), looks each ready task up in the cache by key
//! and then by content (early cutoff), and hands what must run to an [`Executor`], at
//! most as many at once as it takes. Retries, time limits, skipping the dependents of a
//! failed task and Ctrl-C live here once; the executor only runs jobs. The dispatcher
//! prints nothing: it tells the [`Reporter`] what happens ([`Event`]).

use super::executor::{Executor, Job, JobEnd, JobReport};
use super::runner::{
    Event, Origin, Reporter, RunSummary, Status, TaskRecord, TaskSpec, content_key, interrupted,
    spec_of,
};
use super::tasks::Upstream;
use crate::cache::{Cache, EntryManifest, Verification};
use crate::plan::Plan;
use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

pub(crate) struct DispatchOptions<'a> {
    /// Extra attempts for a failing task.
    pub retries: u32,
    /// A running attempt longer than this fails (and is stopped where the executor can).
    pub task_timeout: Option<Duration>,
    /// Besides Ctrl-C, what stops the run (tests).
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

impl DispatchOptions<'_> {
    fn stopped(&self) -> bool {
        interrupted()
            || self
                .stop
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst))
    }
}

enum State {
    Waiting,
    /// Looked up and missing: waiting for the executor to have room.
    Pending,
    Running,
    Done(Box<EntryManifest>),
    Failed,
    Skipped,
}

/// An attempt the executor holds.
struct Flight {
    attempt: u32,
    worker: usize,
    host: Option<String>,
    started: Option<Instant>,
}

/// What a task's job needs of its finished upstream: its direct upstream entries and
/// every transitive one (for costs).
fn job_inputs(plan: &Plan, state: &[State], i: usize) -> (Vec<Upstream>, Vec<EntryManifest>) {
    let done = |j: usize| match &state[j] {
        State::Done(m) => Some((**m).clone()),
        _ => None,
    };
    let upstream = plan.tasks[i]
        .upstream
        .iter()
        .map(|&u| Upstream {
            kind: plan.tasks[u].key_input.kind,
            manifest: done(u).expect("upstream is done"),
            params: plan.tasks[u].key_input.params.clone(),
        })
        .collect();
    (
        upstream,
        super::runner::transitive(plan, i)
            .into_iter()
            .filter_map(done)
            .collect(),
    )
}

struct Dispatcher<'a> {
    plan: &'a Plan,
    cache: &'a Cache,
    origin: &'a Origin,
    opts: &'a DispatchOptions<'a>,
    reporter: &'a mut dyn Reporter,
    state: Vec<State>,
    records: Vec<Option<TaskRecord>>,
    downstream: Vec<Vec<usize>>,
    unsettled: Vec<usize>,
    ready: VecDeque<usize>,
    /// Jobs waiting for room in the executor, in order.
    pending: VecDeque<Job>,
    flights: HashMap<usize, Flight>,
}

impl Dispatcher<'_> {
    fn record(
        &self,
        i: usize,
        status: Status,
        attempts: u32,
        m: Option<&EntryManifest>,
        error: Option<String>,
    ) -> TaskRecord {
        let t = &self.plan.tasks[i];
        TaskRecord {
            key: t.key,
            id: t.id.clone(),
            kind: t.key_input.kind,
            status,
            early_cutoff: false,
            attempts,
            wall_seconds: m.map_or(0.0, |m| m.wall_seconds),
            cpu_seconds: m.map_or(0.0, |m| m.cpu_seconds),
            error,
            log: m.map(|m| self.cache.manifest_path(&m.key)),
            host: None,
        }
    }

    /// Task `i` reached a final state: its dependents may now be ready.
    fn settle(&mut self, i: usize) {
        for k in 0..self.downstream[i].len() {
            let d = self.downstream[i][k];
            self.unsettled[d] -= 1;
            if self.unsettled[d] == 0 {
                self.ready.push_back(d);
            }
        }
    }

    fn skip(&mut self, i: usize, why: String) {
        self.state[i] = State::Skipped;
        self.records[i] = Some(self.record(i, Status::Skipped, 0, None, Some(why.clone())));
        self.reporter.event(
            self.plan,
            &Event::Skipped {
                task: i,
                because: why,
            },
        );
        self.settle(i);
    }

    fn fail(&mut self, i: usize, worker: Option<usize>, attempts: u32, why: String) {
        let mut r = self.record(i, Status::Failed, attempts, None, Some(why));
        r.host = worker
            .and_then(|_| self.flights.get(&i))
            .and_then(|f| f.host.clone());
        self.reporter.event(
            self.plan,
            &Event::Failed {
                task: i,
                worker,
                record: r.clone(),
            },
        );
        self.records[i] = Some(r);
        self.state[i] = State::Failed;
        self.settle(i);
    }

    fn done(&mut self, i: usize, r: TaskRecord, m: EntryManifest) {
        self.records[i] = Some(r);
        self.state[i] = State::Done(Box::new(m));
        self.settle(i);
    }

    fn job(&self, i: usize, attempt: u32) -> Job {
        let (upstream, transitive) = job_inputs(self.plan, &self.state, i);
        Job {
            task: i,
            attempt,
            spec: spec_of(self.origin, self.plan, i),
            upstream,
            transitive,
        }
    }

    /// Settles what can be settled without running (cache hits, early cutoffs, skips)
    /// and queues the rest. Only ready tasks are looked at.
    fn look_up_ready(&mut self) {
        while let Some(i) = self.ready.pop_front() {
            if self.opts.stopped() {
                self.skip(i, "interrupted (Ctrl-C)".into());
                continue;
            }
            let plan = self.plan;
            let ups = &plan.tasks[i].upstream;
            if let Some(&bad) = ups
                .iter()
                .find(|&&u| matches!(self.state[u], State::Failed | State::Skipped))
            {
                self.skip(
                    i,
                    format!("upstream {} did not complete", plan.tasks[bad].id),
                );
                continue;
            }
            let key = plan.tasks[i].key;
            // Reused as is, or (early cutoff) from an entry whose inputs had the same
            // content under another key. A corrupt entry is moved aside first: the task is
            // rebuilt in its place.
            let cached = match self.cache.verify(&key) {
                Verification::Verified(m) => Some((m, false)),
                Verification::Unreadable(e) => {
                    // Neither usable nor known to be corrupt: leave it alone.
                    self.fail(i, None, 0, format!("cannot read its cache entry: {e}"));
                    continue;
                }
                found => {
                    if let Verification::Corrupt(why) = found {
                        self.reporter.event(
                            plan,
                            &Event::Corrupt {
                                task: i,
                                why: why.clone(),
                            },
                        );
                        if let Err(e) = self.cache.quarantine(&key, &why) {
                            self.fail(
                                i,
                                None,
                                0,
                                format!("cannot move its corrupt entry aside: {e}"),
                            );
                            continue;
                        }
                    }
                    let up: Vec<&EntryManifest> = ups
                        .iter()
                        .map(|&u| match &self.state[u] {
                            State::Done(m) => m.as_ref(),
                            _ => unreachable!("a ready task's upstream is done"),
                        })
                        .collect();
                    let ck = content_key(&plan.tasks[i].key_input, &up);
                    self.cache
                        .by_content(&ck)
                        .and_then(|prev| self.cache.alias(&prev, &key, &plan.tasks[i].id).ok())
                        .map(|m| (m, true))
                }
            };
            // A task run alone (`task run`, a farm node) needs its spec: one that is
            // missing or garbled is written again; one that must run is written now.
            if self.cache.read_spec::<TaskSpec>(&key).is_err() {
                let _ = self.cache.write_spec(&key, &spec_of(self.origin, plan, i));
            }
            match cached {
                Some((m, early_cutoff)) => {
                    let mut r = self.record(i, Status::Cached, 0, Some(&m), None);
                    r.early_cutoff = early_cutoff;
                    self.reporter.event(
                        plan,
                        &Event::Cached {
                            task: i,
                            record: r.clone(),
                        },
                    );
                    self.done(i, r, m);
                }
                None => {
                    self.state[i] = State::Pending;
                    let job = self.job(i, 1);
                    self.pending.push_back(job);
                }
            }
        }
    }

    /// An attempt failed: queued again while attempts remain, else failed for good.
    fn attempt_failed(&mut self, i: usize, attempt: u32, worker: usize, error: String) {
        if self.opts.stopped() {
            self.flights.remove(&i);
            self.skip(i, format!("interrupted (Ctrl-C) while running: {error}"));
        } else if attempt <= self.opts.retries {
            self.reporter.event(
                self.plan,
                &Event::Retrying {
                    task: i,
                    worker,
                    error,
                },
            );
            self.flights.remove(&i);
            self.state[i] = State::Pending;
            let job = self.job(i, attempt + 1);
            self.pending.push_front(job);
        } else {
            self.fail(i, Some(worker), attempt, error);
            self.flights.remove(&i);
        }
    }

    fn on_report(&mut self, report: JobReport) {
        match report {
            JobReport::Started {
                task,
                attempt,
                worker,
                host,
            } => {
                let Some(f) = self.flights.get_mut(&task).filter(|f| f.attempt == attempt) else {
                    return;
                };
                f.started = Some(Instant::now());
                f.worker = worker;
                f.host = host;
                self.reporter.event(
                    self.plan,
                    &Event::Started {
                        task,
                        worker,
                        attempt,
                    },
                );
            }
            JobReport::Ended {
                task,
                attempt,
                worker,
                host,
                wall_seconds,
                end,
            } => {
                // An end nobody waits for: an attempt given up on (time limit).
                let Some(f) = self.flights.get_mut(&task).filter(|f| f.attempt == attempt) else {
                    return;
                };
                f.worker = worker;
                if host.is_some() {
                    f.host = host;
                }
                match end {
                    JobEnd::Done(m) => {
                        let f = self.flights.remove(&task).expect("in flight");
                        let mut r = self.record(task, Status::Run, attempt, Some(&m), None);
                        r.wall_seconds = wall_seconds;
                        r.host = f.host;
                        self.reporter.event(
                            self.plan,
                            &Event::Finished {
                                task,
                                worker,
                                record: r.clone(),
                            },
                        );
                        self.done(task, r, *m);
                    }
                    JobEnd::Failed(why) => self.attempt_failed(task, attempt, worker, why),
                    JobEnd::Cancelled => {
                        self.flights.remove(&task);
                        self.skip(task, "interrupted (Ctrl-C)".into());
                    }
                }
            }
        }
    }

    /// Attempts past the time limit fail (and are stopped where the executor can).
    fn enforce_time_limit(&mut self, exec: &mut dyn Executor) {
        let Some(limit) = self.opts.task_timeout else {
            return;
        };
        let late: Vec<(usize, u32, usize)> = self
            .flights
            .iter()
            .filter(|(_, f)| f.started.is_some_and(|s| s.elapsed() > limit))
            .map(|(&i, f)| (i, f.attempt, f.worker))
            .collect();
        for (i, attempt, worker) in late {
            exec.kill(i, attempt);
            self.attempt_failed(
                i,
                attempt,
                worker,
                format!("ran past the time limit of {:.0} s", limit.as_secs_f64()),
            );
        }
    }
}

/// Runs `plan` (planned from `origin`) into `cache` on `exec`.
pub(crate) fn run_plan(
    origin: &Origin,
    plan: &Plan,
    cache: &Cache,
    exec: &mut dyn Executor,
    opts: &DispatchOptions,
    reporter: &mut dyn Reporter,
) -> RunSummary {
    let start = Instant::now();
    let n = plan.tasks.len();
    reporter.event(
        plan,
        &Event::RunStarted {
            tasks: n,
            workers: exec.display_slots(),
            backend: exec.name(),
        },
    );
    let mut downstream: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut unsettled: Vec<usize> = vec![0; n];
    for (i, t) in plan.tasks.iter().enumerate() {
        let mut ups = t.upstream.clone();
        ups.sort_unstable();
        ups.dedup();
        unsettled[i] = ups.len();
        for u in ups {
            downstream[u].push(i);
        }
    }
    let mut d = Dispatcher {
        plan,
        cache,
        origin,
        opts,
        reporter,
        state: (0..n).map(|_| State::Waiting).collect(),
        records: vec![None; n],
        ready: (0..n).filter(|&i| unsettled[i] == 0).collect(),
        downstream,
        unsettled,
        pending: VecDeque::new(),
        flights: HashMap::new(),
    };
    let capacity = exec.capacity().max(1);
    let mut cancelled = false;
    loop {
        d.look_up_ready();
        if opts.stopped() {
            while let Some(job) = d.pending.pop_front() {
                d.skip(job.task, "interrupted (Ctrl-C)".into());
            }
            if !cancelled {
                exec.cancel_all();
                cancelled = true;
            }
            d.look_up_ready();
        }
        let mut submitted = false;
        while d.flights.len() < capacity
            && let Some(job) = d.pending.pop_front()
        {
            d.state[job.task] = State::Running;
            d.flights.insert(
                job.task,
                Flight {
                    attempt: job.attempt,
                    worker: 0,
                    host: None,
                    started: None,
                },
            );
            exec.submit(job);
            submitted = true;
        }
        if submitted {
            exec.flush();
        }
        if d.flights.is_empty() && d.pending.is_empty() && d.ready.is_empty() {
            break;
        }
        if let Some(report) = exec.poll(Duration::from_millis(200)) {
            d.on_report(report);
            // Take every report already there before looking again.
            while let Some(r) = exec.poll(Duration::ZERO) {
                d.on_report(r);
            }
        }
        d.enforce_time_limit(exec);
    }
    let records = d
        .records
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            r.unwrap_or_else(|| TaskRecord {
                key: plan.tasks[i].key,
                id: plan.tasks[i].id.clone(),
                kind: plan.tasks[i].key_input.kind,
                status: Status::Skipped,
                early_cutoff: false,
                attempts: 0,
                wall_seconds: 0.0,
                cpu_seconds: 0.0,
                error: Some("not reached".into()),
                log: None,
                host: None,
            })
        })
        .collect();
    let summary = RunSummary {
        records,
        wall_seconds: start.elapsed().as_secs_f64(),
        interrupted: opts.stopped(),
    };
    d.reporter.event(
        plan,
        &Event::RunFinished {
            wall_seconds: summary.wall_seconds,
            interrupted: summary.interrupted,
        },
    );
    summary
}

#[cfg(test)]
mod tests {
    //! The dispatcher against a fake executor: no renders, only the run's logic.
    use super::*;
    use crate::cubemap::Face;
    use crate::exec::runner::{Silent, content_key};
    use crate::hash::TaskKey;
    use crate::plan::{FaceParams, KeyInput, Task, TaskKind, TaskParams};
    use std::collections::BTreeMap;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// What the fake does with an attempt.
    #[derive(Clone)]
    enum Act {
        /// Writes an entry whose one output holds these bytes.
        Ok(&'static str),
        Fail,
        /// Starts and never ends (until killed).
        Hang,
    }

    /// Runs jobs at once in submission order; per task, one act per attempt (the last one
    /// repeats). Counts what it was asked.
    struct Fake<'a> {
        cache: &'a Cache,
        acts: HashMap<usize, Vec<Act>>,
        queue: VecDeque<JobReport>,
        submitted: Vec<(usize, u32)>,
        killed: Vec<(usize, u32)>,
        cancelled: bool,
        /// Stops the run when this task is submitted.
        stop_at: Option<(usize, &'a AtomicBool)>,
        capacity: usize,
        max_in_flight: usize,
        in_flight: usize,
    }

    impl<'a> Fake<'a> {
        fn new(cache: &'a Cache, acts: &[(usize, Vec<Act>)]) -> Fake<'a> {
            Fake {
                cache,
                acts: acts.iter().cloned().collect(),
                queue: VecDeque::new(),
                submitted: Vec::new(),
                killed: Vec::new(),
                cancelled: false,
                stop_at: None,
                capacity: 2,
                max_in_flight: 0,
                in_flight: 0,
            }
        }

        fn commit(&self, job: &Job, bytes: &str) -> EntryManifest {
            let tmp = self.cache.begin(&job.spec.key).unwrap();
            std::fs::write(tmp.join("out/out.txt"), bytes).unwrap();
            let up: Vec<&EntryManifest> = job.upstream.iter().map(|u| &u.manifest).collect();
            let m = EntryManifest {
                key: job.spec.key,
                id: job.spec.id.clone(),
                kind: job.spec.key_input.kind,
                outputs: BTreeMap::new(),
                wall_seconds: 0.0,
                cpu_seconds: 0.0,
                rays: 0,
                memory_bytes: 0,
                log: String::new(),
                render_cost: None,
                content_key: content_key(&job.spec.key_input, &up),
            };
            self.cache.commit(&tmp, m).unwrap()
        }
    }

    impl Executor for Fake<'_> {
        fn name(&self) -> &'static str {
            "fake"
        }
        fn capacity(&self) -> usize {
            self.capacity
        }
        fn submit(&mut self, job: Job) {
            let (task, attempt) = (job.task, job.attempt);
            self.submitted.push((task, attempt));
            self.in_flight += 1;
            self.max_in_flight = self.max_in_flight.max(self.in_flight);
            if let Some((t, flag)) = self.stop_at
                && t == task
            {
                flag.store(true, Ordering::SeqCst);
            }
            let acts = &self.acts[&task];
            let act = acts[(attempt as usize - 1).min(acts.len() - 1)].clone();
            self.queue.push_back(JobReport::Started {
                task,
                attempt,
                worker: 0,
                host: Some("fake".into()),
            });
            let end = match act {
                Act::Ok(bytes) => JobEnd::Done(Box::new(self.commit(&job, bytes))),
                Act::Fail => JobEnd::Failed(format!("attempt {attempt} failed")),
                Act::Hang => return,
            };
            self.queue.push_back(JobReport::Ended {
                task,
                attempt,
                worker: 0,
                host: Some("fake".into()),
                wall_seconds: 0.0,
                end,
            });
        }
        fn poll(&mut self, timeout: Duration) -> Option<JobReport> {
            let r = self.queue.pop_front();
            if r.is_none() {
                std::thread::sleep(timeout.min(Duration::from_millis(20)));
            }
            if matches!(r, Some(JobReport::Ended { .. })) {
                self.in_flight -= 1;
            }
            r
        }
        fn kill(&mut self, task: usize, attempt: u32) {
            self.killed.push((task, attempt));
            self.in_flight -= 1;
        }
        fn cancel_all(&mut self) {
            self.cancelled = true;
        }
    }

    /// A plan of tasks `name -> upstream names`, in order; `salt` changes a task's key
    /// without changing what the fake writes for it.
    fn plan(tasks: &[(&str, &[usize], u32)]) -> Plan {
        let mut out: Vec<Task> = Vec::new();
        for (id, ups, salt) in tasks {
            let mut keys: Vec<TaskKey> = ups.iter().map(|&u| out[u].key).collect();
            keys.sort();
            let key_input = KeyInput {
                kind: TaskKind::AssembleFace,
                version: 1,
                params: TaskParams::AssembleFace(FaceParams {
                    face: Face::PX,
                    resolution: *salt,
                    tiles: 1,
                }),
                inputs: BTreeMap::new(),
                upstream: keys,
            };
            out.push(Task {
                id: id.to_string(),
                key: key_input.key(),
                key_input,
                upstream: ups.to_vec(),
                shot: None,
                facade: None,
                frame: None,
            });
        }
        Plan {
            tasks: out,
            facades: Vec::new(),
        }
    }

    fn temp_cache(name: &str) -> (Cache, std::path::PathBuf) {
        let dir =
            std::env::temp_dir().join(format!("facade-dispatch-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        (Cache::open(&dir).unwrap(), dir)
    }

    fn origin() -> Origin {
        Origin {
            sequence: "seq.yaml".into(),
            quality: "preview".into(),
        }
    }

    fn opts(retries: u32) -> DispatchOptions<'static> {
        DispatchOptions {
            retries,
            task_timeout: None,
            stop: None,
        }
    }

    fn statuses(s: &RunSummary) -> Vec<Status> {
        s.records.iter().map(|r| r.status).collect()
    }

    #[test]
    fn a_failing_task_is_retried_then_its_dependents_are_skipped_and_the_rest_runs() {
        let (cache, dir) = temp_cache("retry");
        // a -> b -> c, and d alone; b fails every time.
        let p = plan(&[("a", &[], 1), ("b", &[0], 1), ("c", &[1], 1), ("d", &[], 2)]);
        let mut fake = Fake::new(
            &cache,
            &[
                (0, vec![Act::Ok("a")]),
                (1, vec![Act::Fail]),
                (2, vec![Act::Ok("c")]),
                (3, vec![Act::Ok("d")]),
            ],
        );
        let s = run_plan(&origin(), &p, &cache, &mut fake, &opts(2), &mut Silent);
        assert_eq!(
            statuses(&s),
            [Status::Run, Status::Failed, Status::Skipped, Status::Run]
        );
        assert_eq!(s.records[1].attempts, 3, "1 + 2 retries");
        assert_eq!(fake.submitted.iter().filter(|(t, _)| *t == 1).count(), 3);
        assert!(
            !fake.submitted.iter().any(|(t, _)| *t == 2),
            "c never submitted"
        );
        assert!(
            s.records[2]
                .error
                .as_deref()
                .unwrap()
                .contains("upstream b")
        );
        assert!(fake.max_in_flight <= fake.capacity);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_task_that_fails_once_succeeds_on_its_retry() {
        let (cache, dir) = temp_cache("flaky");
        let p = plan(&[("a", &[], 1), ("b", &[0], 1)]);
        let mut fake = Fake::new(
            &cache,
            &[(0, vec![Act::Fail, Act::Ok("a")]), (1, vec![Act::Ok("b")])],
        );
        let s = run_plan(&origin(), &p, &cache, &mut fake, &opts(1), &mut Silent);
        assert_eq!(statuses(&s), [Status::Run, Status::Run]);
        assert_eq!(s.records[0].attempts, 2);
        assert_eq!(s.records[0].host.as_deref(), Some("fake"));
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_rerun_reuses_entries_and_an_upstream_rebuilt_to_the_same_bytes_cuts_off_the_rest() {
        let (cache, dir) = temp_cache("cutoff");
        let acts = [
            (0, vec![Act::Ok("same")]),
            (1, vec![Act::Ok("b")]),
            (2, vec![Act::Ok("c")]),
        ];
        let first = plan(&[("a", &[], 1), ("b", &[0], 1), ("c", &[1], 1)]);
        let mut fake = Fake::new(&cache, &acts);
        run_plan(&origin(), &first, &cache, &mut fake, &opts(0), &mut Silent);
        // The same plan again: all cached, nothing submitted.
        let mut fake = Fake::new(&cache, &acts);
        let s = run_plan(&origin(), &first, &cache, &mut fake, &opts(0), &mut Silent);
        assert_eq!(statuses(&s), [Status::Cached; 3]);
        assert!(fake.submitted.is_empty());
        // `a` changes key (salt) but writes the same bytes: b and c have new keys yet
        // are early cutoffs of the old entries.
        let second = plan(&[("a", &[], 7), ("b", &[0], 1), ("c", &[1], 1)]);
        let mut fake = Fake::new(&cache, &acts);
        let s = run_plan(&origin(), &second, &cache, &mut fake, &opts(0), &mut Silent);
        assert_eq!(statuses(&s), [Status::Run, Status::Cached, Status::Cached]);
        assert!(s.records[1].early_cutoff && s.records[2].early_cutoff);
        assert_eq!(fake.submitted, [(0, 1)]);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_stop_cancels_the_executor_skips_what_has_not_started_and_ends_the_run() {
        let (cache, dir) = temp_cache("cancel");
        // a, then b and c after it; the stop comes as a is submitted.
        let p = plan(&[("a", &[], 1), ("b", &[0], 1), ("c", &[0], 2)]);
        let mut fake = Fake::new(
            &cache,
            &[
                (0, vec![Act::Ok("a")]),
                (1, vec![Act::Ok("b")]),
                (2, vec![Act::Ok("c")]),
            ],
        );
        let stop = AtomicBool::new(false);
        fake.stop_at = Some((0, &stop));
        let o = DispatchOptions {
            retries: 1,
            task_timeout: None,
            stop: Some(&stop),
        };
        let s = run_plan(&origin(), &p, &cache, &mut fake, &o, &mut Silent);
        assert!(s.interrupted && fake.cancelled);
        // What was running finished and is kept; the rest is skipped, not left pending.
        assert_eq!(
            statuses(&s),
            [Status::Run, Status::Skipped, Status::Skipped]
        );
        assert_eq!(fake.submitted, [(0, 1)]);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_task_that_never_returns_is_killed_at_its_time_limit_retried_and_failed() {
        let (cache, dir) = temp_cache("timeout");
        let p = plan(&[("a", &[], 1), ("b", &[0], 1), ("c", &[], 2)]);
        let mut fake = Fake::new(
            &cache,
            &[
                (0, vec![Act::Hang]),
                (1, vec![Act::Ok("b")]),
                (2, vec![Act::Ok("c")]),
            ],
        );
        let o = DispatchOptions {
            retries: 1,
            task_timeout: Some(Duration::from_millis(150)),
            stop: None,
        };
        let t = Instant::now();
        let s = run_plan(&origin(), &p, &cache, &mut fake, &o, &mut Silent);
        assert_eq!(statuses(&s), [Status::Failed, Status::Skipped, Status::Run]);
        assert_eq!(fake.killed, [(0, 1), (0, 2)]);
        assert!(
            s.records[0]
                .error
                .as_deref()
                .unwrap()
                .contains("time limit")
        );
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn the_executor_never_holds_more_than_its_capacity() {
        let (cache, dir) = temp_cache("capacity");
        let names: Vec<String> = (0..20).map(|i| format!("t{i}")).collect();
        let tasks: Vec<(&str, &[usize], u32)> = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.as_str(), &[][..], i as u32))
            .collect();
        let p = plan(&tasks);
        let acts: Vec<(usize, Vec<Act>)> = (0..20).map(|i| (i, vec![Act::Ok("x")])).collect();
        let mut fake = Fake::new(&cache, &acts);
        fake.capacity = 3;
        let s = run_plan(&origin(), &p, &cache, &mut fake, &opts(0), &mut Silent);
        assert!(s.records.iter().all(|r| r.status == Status::Run));
        assert!(fake.max_in_flight <= 3, "{}", fake.max_in_flight);
        let _ = std::fs::remove_dir_all(dir);
    }
}
