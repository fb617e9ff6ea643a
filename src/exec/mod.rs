//! Execution: the dispatcher ([`dispatch`]: what runs when, retries, cutoff, Ctrl-C),
//! the executors it hands tasks to ([`executor`]: worker threads; [`process`]: a child
//! process per task; [`slurm`]: a Slurm job per task), the code a task runs by
//! ([`runner`]) and what each kind of task does ([`tasks`]). Execution only sends
//! events; reporting turns them into progress and records.

pub(crate) mod dispatch;
pub(crate) mod executor;
pub(crate) mod process;
pub mod runner;
pub(crate) mod slurm;
pub(crate) mod tasks;
