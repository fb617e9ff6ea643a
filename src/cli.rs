//! Command-line interface: clap definitions, then resolution into library calls. Only
//! this module, `progress` (run events) and `main.rs` print.

use crate::commands::{self, plan_view::PlanFormat};
use crate::error::{Culprit, InputError, IoError};
use crate::exec::runner::{self, Status};
use crate::facade::FacadeError;
use crate::facade::bake::{self, BakeSettings};
use crate::render::{Aovs, Rect, RenderError, RenderSettings};
use crate::scene;
use crate::settings::{
    self, CaptureSettings, Discontinuity, FacadeSettings, MaxDepth, MeshMode, MeshSettings,
    Setting, SettingError, Spp,
};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};

/// A command line that failed: a command's or a layer's error, with the settings and
/// overrides that came from flags mapped back to those flags (the library names settings,
/// never flags).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("invalid argument {flag}: {message}")]
    Argument { flag: &'static str, message: String },
    #[error(transparent)]
    Command(#[from] commands::Error),
    #[error(transparent)]
    Scene(#[from] scene::LoadError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Facade(#[from] FacadeError),
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("{count} task(s) failed; their dependents were skipped")]
    TasksFailed { count: usize },
}

impl Error {
    fn argument(flag: &'static str, message: impl Into<String>) -> Self {
        Error::Argument {
            flag,
            message: message.into(),
        }
    }

    fn culprit(&self) -> Culprit {
        match self {
            Error::Argument { .. } => Culprit::Input,
            Error::Command(e) => e.culprit(),
            Error::Scene(e) => e.culprit(),
            Error::Render(e) => e.culprit(),
            Error::Facade(e) => e.culprit(),
            Error::Io(_) | Error::TasksFailed { .. } => Culprit::Machine,
        }
    }

    /// The process exit code (documented in the README): 2 bad input, 1 anything else.
    pub fn exit_code(&self) -> i32 {
        self.culprit().exit_code()
    }

    fn input_error(&self) -> Option<&InputError> {
        match self {
            Error::Command(e) => e.input_error(),
            Error::Scene(e) => e.input_error(),
            _ => None,
        }
    }

    /// The full text for a terminal: the message, then the input's excerpt if any.
    pub fn report(&self) -> String {
        match self.input_error().and_then(|e| e.snippet.as_deref()) {
            Some(snippet) => format!("error: {self}\n{snippet}"),
            None => format!("error: {self}"),
        }
    }
}

impl From<crate::sequence::LoadError> for Error {
    fn from(e: crate::sequence::LoadError) -> Self {
        Error::Command(e.into())
    }
}

pub(crate) type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Parser, Debug)]
#[command(
    name = "facade",
    version,
    about = "Render film sets and replace them with Facades"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a sequence (default: the embedded demo): plan, run what the cache lacks, report.
    Run(RunArgs),
    /// Print the plan of a sequence: tasks, keys, cached or to run and why.
    Plan(PlanArgs),
    /// Single tasks.
    #[command(subcommand)]
    Task(TaskCommand),
    /// Rebuild OUTPUT/report/ from the cache (no rendering), or compare two runs.
    Report(ReportArgs),
    /// The cache.
    #[command(subcommand)]
    Cache(CacheCommand),
    /// Write a sequence's uncached tasks for another scheduler.
    #[command(subcommand)]
    Export(ExportCommand),
    /// Render one camera of a scene file to OpenEXR.
    Render(RenderArgs),
    /// Bake a set into a Facade asset (six captured faces, their meshes, USD, manifest).
    Bake(BakeArgs),
}

#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The set (a scene file; its cameras are ignored).
    pub scene: PathBuf,
    /// Capture point X,Y,Z (world units).
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub at: glam::DVec3,
    /// Pixels per face side.
    #[arg(long)]
    pub res: u32,
    /// Tiles per face side (each face is T x T tiles, the unit of farm work).
    #[arg(long, default_value_t = 1)]
    pub tiles: u32,
    /// Samples per pixel of the capture.
    #[arg(long, value_parser = parse_spp)]
    pub spp: Spp,
    /// `uniform:G` (G x G cells per face) or `adaptive:TOL` (relative depth tolerance).
    #[arg(long)]
    pub mesh: MeshMode,
    /// What to do with triangles spanning a depth jump: keep (rubber sheet) or cut (hole).
    #[arg(long, value_enum, default_value_t = Discontinuity::Keep)]
    pub discontinuity: Discontinuity,
    /// Where sky vertices go (default: 10 x the farthest captured depth).
    #[arg(long)]
    pub sky_distance: Option<f64>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Path segments of the capture (as `render --max-depth`; -1 unbounded).
    #[arg(long, default_value_t = MaxDepth::Unbounded, allow_negative_numbers = true)]
    pub max_depth: MaxDepth,
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// The asset directory to write (replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_point(s: &str) -> std::result::Result<glam::DVec3, String> {
    let v: std::result::Result<Vec<f64>, _> =
        s.split(',').map(|p| p.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Ok(glam::DVec3::new(v[0], v[1], v[2]))
        }
        _ => Err(format!(
            "expected X,Y,Z (three finite numbers), found `{s}`"
        )),
    }
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The sequence file. Without one, runs the embedded demo sequence.
    pub sequence: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

#[derive(Args, Debug, Clone, Default)]
pub struct OverrideArgs {
    /// Output folder (default: the sequence's `output`, else ./facade-out).
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Cache folder (default: the sequence's `cache`, else .facade-cache beside it).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Parallel tasks (default: the config's, 0 = one per core).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Where tasks run: local (threads), process (a child per task), slurm (a job per
    /// task). Default: the sequence's `run.backend`, else the config's.
    #[arg(long, value_enum)]
    pub backend: Option<crate::settings::Backend>,
    /// Quality preset of config/default.yaml.
    #[arg(long)]
    pub quality: Option<String>,
}

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The sequence file (default: the embedded demo).
    pub sequence: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = PlanFormat::Text)]
    pub format: PlanFormat,
    #[command(flatten)]
    pub overrides: OverrideArgs,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The output folder of a run (it holds run.json).
    #[arg(required_unless_present = "compare")]
    pub output: Option<PathBuf>,
    /// Compare the reports of two runs: cost and error deltas per shot.
    #[arg(long, num_args = 2, value_names = ["RUN_A", "RUN_B"])]
    pub compare: Option<Vec<PathBuf>>,
}

#[derive(Subcommand, Debug)]
pub enum TaskCommand {
    /// Run tasks alone from their keys and the cache (how a farm node runs them).
    Run {
        /// The tasks' keys (64 hex digits, as `facade plan` prints them), run in turn.
        #[arg(value_parser = parse_task_key, required = true)]
        keys: Vec<crate::hash::TaskKey>,
        #[arg(long)]
        cache: PathBuf,
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
}

fn parse_task_key(s: &str) -> std::result::Result<crate::hash::TaskKey, String> {
    crate::hash::TaskKey::parse(s)
        .ok_or_else(|| format!("expected a 64-digit hex task key, found `{s}`"))
}

#[derive(Subcommand, Debug)]
pub enum ExportCommand {
    /// An Open Job Description job template (jobtemplate-2023-09): a step per stage, a
    /// task per uncached task, each running `facade task run KEY --cache DIR`.
    Openjd {
        /// The sequence file (default: the embedded demo).
        sequence: Option<PathBuf>,
        /// The template file to write.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        overrides: OverrideArgs,
    },
}

#[derive(Subcommand, Debug)]
pub enum CacheCommand {
    /// Disk use of a cache.
    Du {
        #[arg(long, default_value = ".facade-cache")]
        cache: PathBuf,
    },
    /// Remove every entry the given sequences don't need.
    Gc {
        /// The sequences whose entries to keep.
        #[arg(required = true)]
        sequences: Vec<PathBuf>,
        #[arg(long)]
        cache: Option<PathBuf>,
    },
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The scene file (YAML).
    pub scene: PathBuf,
    /// Camera to render (default: the first one in the file).
    #[arg(long)]
    pub camera: Option<String>,
    /// Samples per pixel.
    #[arg(long, value_parser = parse_spp)]
    pub spp: Spp,
    /// Output OpenEXR file. Statistics go beside it as OUT.stats.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Render only the rectangle X,Y,W,H of the image (pixels; row 0 at the top).
    #[arg(long, value_parser = parse_rect)]
    pub tile: Option<Rect>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Path segments (Mitsuba's max_depth): 1 emitters only, 2 direct light, -1 unbounded.
    #[arg(long, default_value_t = MaxDepth::Unbounded, allow_negative_numbers = true)]
    pub max_depth: MaxDepth,
    /// Print statistics.
    #[arg(long)]
    pub stats: bool,
    /// Store R, G, B, A as half floats (Z stays float).
    #[arg(long)]
    pub half: bool,
    /// Extra outputs, comma-separated: albedo, normal.
    #[arg(long, value_delimiter = ',')]
    pub aov: Vec<AovName>,
    /// How next-event estimation picks an emissive triangle, over the scene file's
    /// `light_sampler`: tree (a light BVH) or power.
    #[arg(long)]
    pub light_sampler: Option<LightSamplerName>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightSamplerName {
    Tree,
    Power,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AovName {
    Albedo,
    Normal,
}

fn parse_spp(s: &str) -> std::result::Result<Spp, String> {
    let n: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a whole number of samples per pixel, found `{s}`"))?;
    settings::check_spp(n).map_err(|e| e.message)
}

fn parse_rect(s: &str) -> std::result::Result<Rect, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let nums: std::result::Result<Vec<u32>, _> =
        parts.iter().map(|p| p.trim().parse::<u32>()).collect();
    match nums {
        Ok(v) if v.len() == 4 => Ok(Rect {
            x: v[0],
            y: v[1],
            width: v[2],
            height: v[3],
        }),
        _ => Err(format!(
            "expected X,Y,W,H (four non-negative integers), found `{s}`"
        )),
    }
}

/// How a command that did not fail ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Done,
    /// Stopped by Ctrl-C: finished tasks are in the cache, the rest was not run.
    Interrupted,
}

/// Runs a parsed command line.
/// Installs the limits of the config (and of the file `FACADE_CONFIG` names): call it
/// before the command line is parsed, whose checks (`--spp`) use them.
pub fn install_limits() -> Result<()> {
    crate::settings::limits::install(
        crate::sequence::load::limits_from_config().map_err(sequence_error)?,
    );
    Ok(())
}

pub fn run(cli: Cli) -> Result<Outcome> {
    let done = |r: Result<()>| r.map(|()| Outcome::Done);
    match cli.command {
        Command::Render(args) => done(render_command(args)),
        Command::Run(args) => run_command(args),
        Command::Plan(args) => done(plan_command(args)),
        Command::Report(args) => done(report_command(args)),
        Command::Task(TaskCommand::Run {
            keys,
            cache,
            threads,
        }) => {
            let mut failed = None;
            for (key, r) in commands::task::task_run(&keys, &cache, threads)? {
                match r {
                    Ok(r) => eprintln!(
                        "ran {} ({}) in {:.2} s, {:.2} CPU s",
                        r.id,
                        r.key.short(),
                        r.wall_seconds,
                        r.cpu_seconds
                    ),
                    Err(e) => {
                        if let Some(prev) = failed.replace(e) {
                            eprintln!("error: task {}: {prev}", key.short());
                        }
                    }
                }
            }
            match failed {
                Some(e) => Err(e.into()),
                None => Ok(Outcome::Done),
            }
        }
        Command::Export(ExportCommand::Openjd {
            sequence,
            out,
            overrides: o,
        }) => {
            let (seq, plan) = planned(&sequence, &o)?;
            let e = commands::export::openjd(&seq, &plan, &out)?;
            eprintln!(
                "wrote {}: {} tasks in {} steps ({} cached, left out); run it with `openjd run {}`",
                e.path.display(),
                e.tasks,
                e.steps,
                e.cached,
                e.path.display()
            );
            for p in &e.need_values {
                eprintln!(
                    "note: {p} is not inside the template's folder, so it has no default: pass -p {p}=PATH"
                );
            }
            Ok(Outcome::Done)
        }
        Command::Cache(CacheCommand::Du { cache }) => {
            let du = commands::cache::du(&cache)?;
            for (k, v) in &du.bytes {
                println!("{k:8} {:10.2} MiB", *v as f64 / 1048576.0);
            }
            println!(
                "{:8} {:10.2} MiB in {} entries",
                "total",
                du.bytes.values().sum::<u64>() as f64 / 1048576.0,
                du.entries
            );
            Ok(Outcome::Done)
        }
        Command::Cache(CacheCommand::Gc { sequences, cache }) => {
            let (n, bytes) = commands::cache::gc(&sequences, cache.as_deref())?;
            println!(
                "removed {n} entries, freed {:.2} MiB",
                bytes as f64 / 1048576.0
            );
            Ok(Outcome::Done)
        }
        Command::Bake(args) => done(bake_command(args)),
    }
}

/// The flag that sets a setting (the library names settings, never flags).
fn flag_of(setting: Setting) -> &'static str {
    match setting {
        Setting::CapturePoint => "--at",
        Setting::Resolution => "--res",
        Setting::Tiles => "--tiles",
        Setting::Spp => "--spp",
        Setting::MaxDepth => "--max-depth",
        Setting::Mesh => "--mesh",
        Setting::SkyDistance => "--sky-distance",
    }
}

fn setting_error(e: SettingError) -> Error {
    Error::argument(flag_of(e.setting), e.message)
}

/// A bake error as the command line reports it: a setting names its flag (bake has no
/// camera or tile flags, so a render error inside it names none).
fn facade_error(e: FacadeError) -> Error {
    match e {
        FacadeError::Setting(e) => setting_error(e),
        e => Error::Facade(e),
    }
}

fn report_command(args: ReportArgs) -> Result<()> {
    match args {
        ReportArgs {
            compare: Some(runs),
            ..
        } => print!("{}", commands::report::compare_reports(&runs[0], &runs[1])?),
        ReportArgs {
            output: Some(out), ..
        } => {
            let dir = commands::report::rebuild_report(&out)?;
            eprintln!("report: {}", dir.join("index.html").display());
        }
        _ => {
            return Err(Error::argument(
                "OUTPUT",
                "name a run's output folder, or --compare RUN_A RUN_B",
            ));
        }
    }
    Ok(())
}

fn bake_command(args: BakeArgs) -> Result<()> {
    let settings = BakeSettings {
        facade: FacadeSettings {
            capture: CaptureSettings {
                at: args.at,
                resolution: args.res,
                tiles: args.tiles,
                spp: args.spp,
                seed: args.seed,
                max_depth: args.max_depth,
            },
            mesh: MeshSettings {
                mode: args.mesh,
                discontinuity: args.discontinuity,
                sky_distance: args.sky_distance,
            },
        },
        threads: args.threads,
    };
    // Every setting before the set is loaded: bad flags fail fast and write nothing.
    settings.facade.check().map_err(setting_error)?;
    let set = scene::load_file(&args.scene)?;
    for w in &set.warnings {
        eprintln!("warning: {w}");
    }
    let bar = indicatif::ProgressBar::new(6 * (args.tiles as u64).pow(2));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "capturing [{bar:40}] {pos}/{len} tiles, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    let baked = bake::bake(&set, &settings, &args.out, &|face, tx, ty| {
        bar.set_message(format!("(last: {} {tx},{ty})", face.name()));
        bar.inc(1);
    })
    .map_err(facade_error)?;
    bar.finish_and_clear();
    let manifest = &baked.manifest;
    eprintln!("face  vertices  triangles  edge-on  max depth error  uncovered");
    for f in &manifest.faces {
        eprintln!(
            "{:4}  {:8}  {:9}  {:7}  {:15.3e}  {:9.4}",
            f.face, f.vertices, f.triangles, f.discontinuities, f.max_depth_error, f.uncovered
        );
    }
    eprintln!(
        "wrote {} ({} triangles, mesh {}, depth range {}, sky at {:.4e}) in {:.2} s, {:.2} CPU s",
        args.out.display(),
        manifest.triangles,
        manifest.settings.mesh.mode,
        manifest
            .depth_range
            .map_or("all sky".to_string(), |[a, b]| format!("{a:.4e}..{b:.4e}")),
        manifest.sky_distance,
        baked.wall_seconds,
        baked.cpu_seconds
    );
    Ok(())
}

fn check_output_dir(out: &Path) -> Result<()> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(Error::argument(
            "--out",
            format!("the folder {} does not exist", dir.display()),
        ));
    }
    Ok(())
}

/// A render error as the command line reports it: the camera or tile a flag named.
fn render_error(e: RenderError) -> Error {
    match e {
        RenderError::NoSuchCamera { .. } => Error::argument("--camera", e.to_string()),
        RenderError::TileOutside { .. } => Error::argument("--tile", e.to_string()),
        e => Error::Render(e),
    }
}

fn render_command(args: RenderArgs) -> Result<()> {
    check_output_dir(&args.out)?;
    let mut scene = scene::load_file(&args.scene)?;
    if let Some(s) = args.light_sampler {
        scene.light_sampler = match s {
            LightSamplerName::Tree => scene::LightSampler::Tree,
            LightSamplerName::Power => scene::LightSampler::Power,
        };
    }
    let settings = RenderSettings {
        camera: args.camera.clone(),
        spp: args.spp,
        seed: args.seed,
        max_depth: args.max_depth,
        tile: args.tile,
        threads: args.threads,
        aovs: Aovs {
            albedo: args.aov.contains(&AovName::Albedo),
            normal: args.aov.contains(&AovName::Normal),
        },
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} rows, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    let r = commands::render::render_to_file(
        &scene,
        &settings,
        &args.out,
        args.half,
        &|camera, rows| {
            bar.set_length(rows);
            bar.set_message(format!("rendering {camera}"));
        },
        &|k| bar.inc(k),
    )
    .map_err(render_error)?;
    bar.finish_and_clear();
    if r.degenerate_triangles > 0 {
        eprintln!(
            "warning: skipped {} triangle(s) that are degenerate at f32 precision relative to camera `{}`",
            r.degenerate_triangles, r.camera
        );
    }
    if r.duplicate_triangles > 0 {
        eprintln!(
            "warning: skipped {} triangle(s) that exactly duplicate another (same vertices, material and emission)",
            r.duplicate_triangles
        );
    }
    if r.half_overflow > 0 {
        eprintln!(
            "warning: {} value(s) exceed the half-float range (65504) and were stored as infinity; drop --half to keep them",
            r.half_overflow
        );
    }
    if r.stats.nonfinite_samples_dropped > 0 {
        eprintln!(
            "warning: {} non-finite sample(s) were dropped",
            r.stats.nonfinite_samples_dropped
        );
    }
    if args.stats {
        eprintln!("{}", r.stats);
    }
    eprintln!(
        "wrote {} ({} x {}, {} spp) and {}",
        args.out.display(),
        r.width,
        r.height,
        settings.spp,
        r.stats_path.display()
    );
    Ok(())
}

fn overrides(o: &OverrideArgs) -> crate::sequence::Overrides {
    crate::sequence::Overrides {
        quality: o.quality.clone(),
        output: o.output.clone(),
        cache: o.cache.clone(),
        workers: o.workers,
        backend: o.backend,
    }
}

/// A sequence error as the command line reports it: a quality override names its flag.
fn sequence_error(e: crate::sequence::LoadError) -> Error {
    match e {
        crate::sequence::LoadError::UnknownQuality { .. } => {
            Error::argument("--quality", e.to_string())
        }
        e => Error::from(e),
    }
}

/// The sequence to use: the given file, or the embedded demo written under the output.
fn sequence_path(given: &Option<PathBuf>, o: &OverrideArgs) -> Result<PathBuf> {
    match given {
        Some(p) => Ok(p.clone()),
        None => Ok(commands::demo::materialise_demo(
            &o.output
                .clone()
                .unwrap_or_else(|| PathBuf::from("facade-out"))
                .join("demo-sequence"),
        )?),
    }
}

/// The sequence a run or an export names (default: the demo, into ./facade-out/),
/// loaded and planned, its warnings printed.
fn planned(
    sequence: &Option<PathBuf>,
    o: &OverrideArgs,
) -> Result<(crate::sequence::Sequence, crate::plan::Plan)> {
    let path = sequence_path(sequence, o)?;
    let mut ov = overrides(o);
    if sequence.is_none() && ov.output.is_none() {
        ov.output = Some(PathBuf::from("facade-out"));
    }
    let commands::run::Planned {
        seq,
        plan,
        warnings,
    } = commands::run::load_and_plan(&path, &ov).map_err(sequence_error)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok((seq, plan))
}

fn run_command(args: RunArgs) -> Result<Outcome> {
    let (seq, plan) = planned(&args.sequence, &args.overrides)?;
    runner::stop_on_ctrl_c();
    let r = commands::run::run_sequence(&seq, &plan, &mut crate::progress::Progress::new())?;
    let count = |s| r.summary.records.iter().filter(|x| x.status == s).count();
    eprintln!(
        "{}: {} tasks: {} run, {} cached, {} failed, {} skipped in {:.1} s",
        seq.name,
        r.summary.records.len(),
        count(Status::Run),
        count(Status::Cached),
        count(Status::Failed),
        count(Status::Skipped),
        r.summary.wall_seconds
    );
    if r.summary.interrupted {
        eprintln!("interrupted: finished tasks are in the cache; run again to resume");
        return Ok(Outcome::Interrupted);
    }
    if !r.failed.is_empty() {
        for (id, err, log) in &r.failed {
            eprintln!(
                "failed: {id}: {err}{}",
                log.as_ref()
                    .map_or(String::new(), |l| format!(" (log: {})", l.display()))
            );
        }
        return Err(Error::TasksFailed {
            count: r.failed.len(),
        });
    }
    eprintln!("report: {}", r.report_dir.join("report.md").display());
    eprintln!("run record: {}", seq.output.join("run.json").display());
    Ok(Outcome::Done)
}

fn plan_command(args: PlanArgs) -> Result<()> {
    let path = sequence_path(&args.sequence, &args.overrides)?;
    let commands::run::Planned {
        seq,
        plan,
        warnings,
    } = commands::run::load_and_plan(&path, &overrides(&args.overrides)).map_err(sequence_error)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    print!(
        "{}",
        commands::plan_view::format_plan(&seq, &plan, args.format)?
    );
    Ok(())
}
