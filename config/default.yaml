# facade's defaults, compiled into the binary. A sequence's own settings override these
# key by key, and command-line flags override both.

# The quality preset a sequence gets when it names none (`quality:` in the sequence,
# or --quality on the command line).
quality: preview

presets:
  # Fast enough to check a sequence end to end on a laptop.
  preview:
    # The shots' production settings: image size (validation renders are this times
    # `resolution_scale`) and samples per pixel. Costs are projected to them.
    resolution: [320, 180]
    spp: 64
    # Render every frame of each shot at those settings (with its Facade; the full set
    # for a shot without one) to OUTPUT/shots/<shot>/<shot>.####.exr, `chunk` frames a task.
    frames: { render: false, chunk: 8 }
    facade:
      # Pixels per face side (a power of two for adaptive meshes). A face covers 90
      # degrees: 256 would match a 160-pixel-wide, 50-degree shot for `visible` use;
      # lighting needs less.
      resolution: 128
      tiles: 2                # tiles per face side: 6 x 2 x 2 = 24 capture tasks
      spp: 32                 # samples per pixel of the capture
      mesh: adaptive:0.01     # uniform:G, or adaptive:TOL (relative depth tolerance)
      # keep (rubber sheets) or cut (holes) at depth jumps. Seen from the capture point a
      # rubber sheet is edge-on and invisible while a hole shows black; away from it
      # (lighting a foreground that moves) cutting is more accurate (docs/facade.md).
      discontinuity: cut
      # Automatic Facades (shots with `facade: auto`) get the cheapest settings of a
      # ladder below these whose bias meets the budget of every shot they serve
      # (docs/measurement.md); false keeps these settings. Explicit Facades keep theirs.
      select: true
    validate:
      frames: [first, last]   # first, middle, last, or frame numbers
      resolution_scale: 0.5   # of `resolution`
      # Validation renders (the full-set reference and the Facade render) go in rounds,
      # from `spp`, until each one's noise is a tenth of `error_budget`, up to `max_spp`.
      spp: 16
      max_spp: 4096
      error_budget: 0.05      # largest acceptable bias (relMSE) of the Facade render
  # What a production review would look at.
  final:
    resolution: [1920, 1080]
    spp: 256
    frames: { render: true, chunk: 4 }
    facade:
      resolution: 512
      tiles: 4
      spp: 256
      mesh: adaptive:0.002
      discontinuity: cut
      select: true
    validate:
      frames: [first, middle, last]
      resolution_scale: 0.25
      spp: 64
      max_spp: 16384
      error_budget: 0.01

# How tasks run; a sequence's own `run:` block overrides these key by key, --backend and
# --workers override both (docs/farm.md).
run:
  # local: worker threads in this process; process: each task a `facade task run` child
  # (a crash in one task can't take the run down); slurm: each task a Slurm job.
  backend: local
  workers: 0                  # local and process: tasks at once (0: one per core)
  retries: 1                  # extra attempts for a failing task before giving up on it
  task_timeout_s: null        # a running attempt longer than this fails (null: no limit)
  slurm:
    partition: null           # --partition (null: the cluster's default)
    account: null             # --account
    time_limit: null          # --time per job, in Slurm's syntax (30, 1:00:00, 1-0)
    cpus_per_task: 1          # --cpus-per-task, also each task's render threads
    extra_args: []            # more sbatch options, one argument each
    max_jobs: 200             # jobs in the queue at once, at most
    tasks_per_job: 1          # ready tasks of one kind that share a job
    poll_seconds: 0.5         # between two squeue calls
  # A shot reuses a Facade (facade: auto) while the parallax its camera path causes on
  # the nearest captured surface stays under this many pixels of that shot.
  parallax_pixels: 2.0
  # Optional price of one core-hour (any currency): the report then shows money too.
  price_per_core_hour: null

# What input may ask for, checked where it is read, before anything is allocated or
# written (docs/limits.md). Sized for 24 GiB machines. To raise one, put `limits:` with
# the keys to change in a YAML file and name it in the FACADE_CONFIG environment variable.
limits:
  image_pixels: 268435456     # width x height of one image (16384 x 16384)
  texture_pixels: 67108864    # width x height of one texture (8192 x 8192)
  face_resolution: 8192       # pixels per side of a Facade face
  spp: 1048576                # samples per pixel
  triangles: 100000000        # triangles of one scene (a set, a foreground)
  name_bytes: 200             # bytes of a sequence, shot or Facade name
  yaml_bytes: 268435456       # bytes of a YAML file
  yaml_nodes: 20000000        # values (scalars, lists, mappings) in one YAML file
  yaml_depth: 64              # nesting of YAML lists and mappings
  sweep_points: 256           # combinations of a sweep's axes
