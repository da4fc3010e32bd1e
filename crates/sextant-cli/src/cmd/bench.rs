//! `sextant bench raycast` and `sextant bench filter`: ray-casting and filter throughput on
//! a map, as ../CONTRACT.md's benchmark rules say (medians of at least 5 repetitions,
//! interleaved between the things compared, one run, one machine).
//!
//! `bench raycast` builds every backend (or those named), then for each one measures, on
//! queries drawn with a fixed seed:
//! - `rays_per_s_random`: random queries, uniform over the enclosed free space (uniform
//!   inside the cell, uniform heading), one ray per query;
//! - `rays_per_s_filter`: the filter pattern on a tight cloud, as the RangeLibc peer does:
//!   4000 particles (`--particles`) around one free pose, σ 0.5 m in x and y and 0.4 rad in
//!   heading, × 61 beams (`--beams`) evenly over 270°;
//! - `rays_per_s_filter_global`: the same with the particles uniform over the free space;
//! - `rays_per_s_filter_best`, `rays_per_s_filter_global_best`: the fastest repetition of
//!   each, beside the medians, because the RangeLibc peer's script reports the best of its
//!   repetitions (../CONTRACT.md asks for medians: those are the figures above);
//! - the error against the exact reference on `--error-rays` random queries, in pixels
//!   (cells): mean, p95, p99, max, and `frac_over_max_range`, the fraction of queries where
//!   the backend answers max range while the exact range is at least one pixel shorter
//!   (every backend clamps to max range, so raw ranges beyond it cannot occur);
//! - `build_s` (median of the build repetitions), `heap_bytes` (counted by the backend)
//!   and the growth of the process's resident set over the first build (`rss_delta_bytes`).
//!
//! A repetition times every backend and pattern in turn. One sample repeats a batch call
//! for 60 ms on each thread count of `--threads 1,2`, the counts taking turns of 10 ms,
//! so that all of them are timed through the same moments of the machine. The reported
//! rates are medians over `--reps` repetitions; `filter_speedup` and
//! `filter_global_speedup` are the medians of the per-repetition ratios to the first
//! thread count, so that a change of the machine's speed between repetitions (a shared
//! host's load) does not enter the ratio.
//!
//! `bench filter` runs full filter steps (motion sampling, casting, beam-table weighting,
//! systematic resampling at every step) against a scan cast with the exact reference from
//! a fixed true pose, and reports the median steps per second over `--reps` repetitions of
//! `--steps` steps.
//!
//! `--json FILE` writes, for `raycast`, a list with one object per backend and thread
//! count; for `filter`, one object.

use anyhow::{Context as _, bail};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::filter::{FilterConfig, ParticleFilter};
use sextant::map::OccupancyGrid;
use sextant::models::{BeamModelParams, BeamTable, MotionModel, OdomStep};
use sextant::raycast::{Backend, BuildOptions, ExactCaster, RayCast, RayCastConfig};
use sextant::{CellIndex, Pose2};
use std::f64::consts::{PI, TAU};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `bench raycast`.
#[derive(clap::Args)]
pub struct BenchRaycastArgs {
    /// The map_server YAML.
    #[arg(long)]
    pub map: PathBuf,
    /// Max range, metres.
    #[arg(long, default_value_t = 10.0)]
    pub max_range_m: f64,
    /// Heading bins of the table backends.
    #[arg(long, default_value_t = 112)]
    pub theta_bins: usize,
    /// Thread counts to time, comma separated (interleaved); e.g. `1,2`.
    #[arg(long, default_value = "1", value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// Backends to run, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub backends: Vec<String>,
    /// Repetitions of every timing (medians are reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Random queries per timed batch.
    #[arg(long, default_value_t = 200_000)]
    pub rays: usize,
    /// Random queries for the error statistics.
    #[arg(long, default_value_t = 100_000)]
    pub error_rays: usize,
    /// Particles of the filter patterns.
    #[arg(long, default_value_t = 4000)]
    pub particles: usize,
    /// Beams of the filter patterns, evenly over 270°.
    #[arg(long, default_value_t = 61)]
    pub beams: usize,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Arguments of `bench filter`.
#[derive(clap::Args)]
pub struct BenchFilterArgs {
    /// The map_server YAML.
    #[arg(long)]
    pub map: PathBuf,
    /// Particles.
    #[arg(long, default_value_t = 4000)]
    pub particles: usize,
    /// Beams per scan, evenly over 270°.
    #[arg(long, default_value_t = 61)]
    pub beams: usize,
    /// Ray-casting backend (default: the filter's default).
    #[arg(long)]
    pub backend: Option<String>,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Max range, metres.
    #[arg(long, default_value_t = 10.0)]
    pub max_range_m: f64,
    /// Heading bins of the table backends.
    #[arg(long, default_value_t = 112)]
    pub theta_bins: usize,
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Filter steps per repetition.
    #[arg(long, default_value_t = 40)]
    pub steps: usize,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the result as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// One line of `bench raycast --json`.
#[derive(Debug, Clone, serde::Serialize)]
struct RaycastResult {
    backend: &'static str,
    exact: bool,
    threads: usize,
    build_s: f64,
    heap_bytes: usize,
    rss_delta_bytes: i64,
    rays_per_s_random: f64,
    rays_per_s_filter: f64,
    rays_per_s_filter_global: f64,
    /// `rays_per_s_filter` over the first thread count's, as the median of the ratios of
    /// the samples paired by repetition (1 for the first thread count itself).
    filter_speedup: f64,
    /// The same for `rays_per_s_filter_global`.
    filter_global_speedup: f64,
    /// The fastest sample of `rays_per_s_filter` over the repetitions: the statistic of
    /// the RangeLibc peer's script (best of its repetitions), to compare like with like.
    rays_per_s_filter_best: f64,
    /// The same for `rays_per_s_filter_global`.
    rays_per_s_filter_global_best: f64,
    err_mean_px: f64,
    err_p95_px: f64,
    err_p99_px: f64,
    err_max_px: f64,
    frac_over_max_range: f64,
    max_range_m: f64,
    theta_bins: usize,
    particles: usize,
    beams: usize,
    reps: usize,
    map: String,
}

/// `bench filter --json`.
#[derive(Debug, Clone, serde::Serialize)]
struct FilterResult {
    particles: usize,
    beams: usize,
    threads: usize,
    backend: &'static str,
    steps_per_s: f64,
    ms_per_step: f64,
    build_s: f64,
    reps: usize,
    steps: usize,
    map: String,
}

/// Runs `bench raycast`.
pub fn run_raycast(args: BenchRaycastArgs) -> anyhow::Result<()> {
    if args.reps == 0
        || args.threads.contains(&0)
        || args.beams == 0
        || args.particles == 0
        || args.rays == 0
        || args.error_rays == 0
    {
        bail!(
            "--reps, --threads, --beams, --particles, --rays and --error-rays must be at least 1"
        );
    }
    let map = sextant_io::load_map(&args.map)?;
    let grid = &map.grid;
    let backends = parse_backends(&args.backends)?;
    let config = RayCastConfig {
        max_range_m: args.max_range_m,
        unknown_blocks: false,
    };
    let options = BuildOptions {
        theta_bins: args.theta_bins,
    };
    let free = FreeCells::new(grid)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
    let random = free.random_poses(args.rays, &mut rng);
    let tight = free.tight_cloud(args.particles, &mut rng);
    let global = free.random_poses(args.particles, &mut rng);
    let errors_at = free.random_poses(args.error_rays, &mut rng);
    let beams = beam_angles(args.beams);

    // Build every backend, the builds interleaved; keep the last one of each.
    let mut casters: Vec<Option<Box<dyn RayCast>>> = backends.iter().map(|_| None).collect();
    let mut build_s = vec![Vec::new(); backends.len()];
    let mut rss_delta = vec![0i64; backends.len()];
    for rep in 0..args.reps {
        for (i, b) in backends.iter().enumerate() {
            casters[i] = None;
            let rss0 = rss_bytes();
            let t0 = Instant::now();
            let c = b.build_with(grid, config, options)?;
            build_s[i].push(t0.elapsed().as_secs_f64());
            if rep == 0 {
                rss_delta[i] = rss_bytes() - rss0;
            }
            casters[i] = Some(c);
        }
    }
    let casters: Vec<Box<dyn RayCast>> = casters.into_iter().flatten().collect();
    eprintln!(
        "built {} backends; resident set {:.0} MiB",
        casters.len(),
        rss_bytes() as f64 / 1048576.0
    );

    // Errors against the exact reference.
    let exact = ExactCaster::new(grid, config)?;
    let res = grid.geometry().resolution_m();
    let mut reference = vec![0f32; errors_at.len()];
    exact.cast_batch(&errors_at, &[0.0], &mut reference);
    let errors: Vec<ErrorStats> = casters
        .iter()
        .map(|c| {
            let mut got = vec![0f32; errors_at.len()];
            c.cast_batch(&errors_at, &[0.0], &mut got);
            ErrorStats::new(&reference, &got, res, args.max_range_m)
        })
        .collect();

    // Timings, interleaved between backends and thread counts.
    let pools: Vec<rayon::ThreadPool> = args
        .threads
        .iter()
        .map(|&n| rayon::ThreadPoolBuilder::new().num_threads(n).build())
        .collect::<Result<_, _>>()?;
    let patterns: [(&[Pose2], &[f64]); 3] =
        [(&random, &[0.0]), (&tight, &beams), (&global, &beams)];
    let mut out: Vec<Vec<f32>> = patterns
        .iter()
        .map(|(p, b)| vec![0f32; p.len() * b.len()])
        .collect();
    // samples[pool][backend][pattern] = rays/s per repetition.
    let mut samples = vec![vec![vec![Vec::new(); 3]; casters.len()]; pools.len()];
    for rep in 0..=args.reps {
        for (ci, c) in casters.iter().enumerate() {
            for (k, (poses, b)) in patterns.iter().enumerate() {
                let rates = rays_per_s(&pools, c.as_ref(), poses, b, &mut out[k]);
                // Repetition 0 warms caches and the pools up and is not counted.
                if rep > 0 {
                    for (pi, rate) in rates.into_iter().enumerate() {
                        samples[pi][ci][k].push(rate);
                    }
                }
            }
        }
    }

    let mut results = Vec::new();
    for (pi, &threads) in args.threads.iter().enumerate() {
        for (ci, c) in casters.iter().enumerate() {
            let e = &errors[ci];
            results.push(RaycastResult {
                backend: c.name(),
                exact: backends[ci].is_exact(),
                threads,
                build_s: median(&build_s[ci]),
                heap_bytes: c.heap_bytes(),
                rss_delta_bytes: rss_delta[ci],
                rays_per_s_random: median(&samples[pi][ci][0]),
                rays_per_s_filter: median(&samples[pi][ci][1]),
                rays_per_s_filter_global: median(&samples[pi][ci][2]),
                filter_speedup: paired_speedup(&samples[pi][ci][1], &samples[0][ci][1]),
                filter_global_speedup: paired_speedup(&samples[pi][ci][2], &samples[0][ci][2]),
                rays_per_s_filter_best: best(&samples[pi][ci][1]),
                rays_per_s_filter_global_best: best(&samples[pi][ci][2]),
                err_mean_px: e.mean,
                err_p95_px: e.p95,
                err_p99_px: e.p99,
                err_max_px: e.max,
                frac_over_max_range: e.frac_over_max,
                max_range_m: args.max_range_m,
                theta_bins: args.theta_bins,
                particles: args.particles,
                beams: args.beams,
                reps: args.reps,
                map: args.map.display().to_string(),
            });
        }
    }
    print_raycast_table(&results);
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&results)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Runs `bench filter`.
pub fn run_filter(args: BenchFilterArgs) -> anyhow::Result<()> {
    if args.reps == 0
        || args.threads == 0
        || args.steps == 0
        || args.beams == 0
        || args.particles == 0
    {
        bail!("--reps, --threads, --steps, --beams and --particles must be at least 1");
    }
    if args.particles > sextant::filter::MAX_PARTICLES {
        bail!(
            "--particles must be at most {} (the filter's limit)",
            sextant::filter::MAX_PARTICLES
        );
    }
    let backend = match &args.backend {
        Some(name) => parse_backends(std::slice::from_ref(name))?[0],
        None => Backend::default(),
    };
    let map = sextant_io::load_map(&args.map)?;
    let grid = &map.grid;
    let config = RayCastConfig {
        max_range_m: args.max_range_m,
        unknown_blocks: false,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let free = FreeCells::new(grid)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
    let truth = free.tight_cloud(1, &mut rng)[0];
    let beams = beam_angles(args.beams);
    let t0 = Instant::now();
    let caster = pool.install(|| {
        backend.build_with(
            grid,
            config,
            BuildOptions {
                theta_bins: args.theta_bins,
            },
        )
    })?;
    let build_s = t0.elapsed().as_secs_f64();

    // The scan: exact ranges from the true pose with 2 cm noise.
    let exact = ExactCaster::new(grid, config)?;
    let cell_m = grid.geometry().resolution_m();
    let table = BeamTable::new(
        &BeamModelParams::seed_report(),
        BeamTable::default_width(args.max_range_m, cell_m),
        cell_m,
    )?;
    let noise = Normal::new(0.0, 0.02)?;
    let measured: Vec<usize> = beams
        .iter()
        .map(|&a| {
            let r = exact.cast(truth.translation(), truth.theta + a) + noise.sample(&mut rng);
            table.cell_of_range(r)
        })
        .collect();

    let model = MotionModel::default();
    // Forward and back in turn: the scan is the one taken at `truth`, so the cloud must
    // stay there (driving on would carry it through the walls, out of the space the
    // filter is meant for and the table backends cover).
    let steps = [1.0, -1.0].map(|sign: f64| OdomStep {
        dt_s: 0.025,
        speed_mps: sign,
        yaw_rate_rps: 0.1 * sign,
        delta: Pose2::new(0.025 * sign, 0.0, 0.0025 * sign),
    });
    let mut filter = ParticleFilter::new(
        FilterConfig {
            particles: args.particles,
            beams: args.beams,
            ..FilterConfig::default()
        },
        args.seed,
    );
    filter.init_gaussian(truth, [0.5, 0.5, 0.4]);
    let mut parity = 0;
    let mut one_step = |f: &mut ParticleFilter| {
        parity ^= 1;
        f.predict(&model, &steps[parity]);
        f.weigh(caster.as_ref(), &table, Pose2::IDENTITY, &beams, &measured);
        f.resample();
    };
    let mut rates = Vec::new();
    pool.install(|| {
        for _ in 0..3 {
            one_step(&mut filter);
        }
        for _ in 0..args.reps {
            let t = Instant::now();
            for _ in 0..args.steps {
                one_step(&mut filter);
            }
            rates.push(args.steps as f64 / t.elapsed().as_secs_f64());
        }
    });
    let steps_per_s = median(&rates);
    let result = FilterResult {
        particles: args.particles,
        beams: args.beams,
        threads: args.threads,
        backend: backend.name(),
        steps_per_s,
        ms_per_step: 1000.0 / steps_per_s,
        build_s,
        reps: args.reps,
        steps: args.steps,
        map: args.map.display().to_string(),
    };
    println!(
        "bench filter: {} particles x {} beams, {} thread(s), backend {}: {:.1} steps/s ({:.2} ms/step; median of {} x {} steps; build {:.2} s)",
        result.particles,
        result.beams,
        result.threads,
        result.backend,
        result.steps_per_s,
        result.ms_per_step,
        result.reps,
        result.steps,
        result.build_s
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&result)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

fn parse_backends(names: &[String]) -> anyhow::Result<Vec<Backend>> {
    if names.is_empty() {
        return Ok(Backend::ALL.to_vec());
    }
    names
        .iter()
        .map(|n| {
            Backend::from_name(n).with_context(|| {
                let known: Vec<&str> = Backend::ALL.iter().map(|b| b.name()).collect();
                format!("unknown backend `{n}` (known: {})", known.join(", "))
            })
        })
        .collect()
}

/// `k` beam angles evenly over 270°, as the peer's `np.linspace(-fov/2, fov/2, k)`.
fn beam_angles(k: usize) -> Vec<f64> {
    let fov = 1.5 * PI;
    if k == 1 {
        return vec![0.0];
    }
    (0..k)
        .map(|j| -fov / 2.0 + fov * j as f64 / (k - 1) as f64)
        .collect()
}

/// The enclosed free space of ../CONTRACT.md, for drawing queries.
struct FreeCells<'a> {
    grid: &'a OccupancyGrid,
    cells: Vec<usize>,
}

impl<'a> FreeCells<'a> {
    fn new(grid: &'a OccupancyGrid) -> anyhow::Result<Self> {
        let cells: Vec<usize> = grid
            .enclosed_free_mask()
            .iter()
            .enumerate()
            .filter_map(|(i, &m)| m.then_some(i))
            .collect();
        if cells.is_empty() {
            bail!("the map has no enclosed free space to draw queries from");
        }
        Ok(Self { grid, cells })
    }

    /// A uniform point of a uniformly drawn free cell, with a uniform heading.
    fn random_pose(&self, rng: &mut Xoshiro256PlusPlus) -> Pose2 {
        let g = self.grid.geometry();
        let cell = g.cell_at(self.cells[rng.random_range(0..self.cells.len())]);
        let p = g.cells_to_map(sextant::Point2::new(
            cell.col as f64 + rng.random::<f64>(),
            cell.row as f64 + rng.random::<f64>(),
        ));
        Pose2::new(p.x, p.y, rng.random::<f64>() * TAU)
    }

    fn random_poses(&self, n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<Pose2> {
        (0..n).map(|_| self.random_pose(rng)).collect()
    }

    /// `n` poses around one free cell's centre: σ 0.5 m in x and y, 0.4 rad in heading.
    fn tight_cloud(&self, n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<Pose2> {
        let g = self.grid.geometry();
        let cell: CellIndex = g.cell_at(self.cells[rng.random_range(0..self.cells.len())]);
        let c = g.center_of(cell);
        let heading = rng.random::<f64>() * TAU;
        let (xy, th) = (
            Normal::new(0.0, 0.5).unwrap(),
            Normal::new(0.0, 0.4).unwrap(),
        );
        (0..n)
            .map(|_| {
                Pose2::new(
                    c.x + xy.sample(rng),
                    c.y + xy.sample(rng),
                    heading + th.sample(rng),
                )
            })
            .collect()
    }
}

/// Time one pool spends on each turn of [`rays_per_s`] (at least).
const TURN: Duration = Duration::from_millis(10);
/// Time each pool spends on one sample of [`rays_per_s`] (at least).
const WINDOW: Duration = Duration::from_millis(60);

/// Rays per second of repeated batch calls on each pool. The pools take turns of at least
/// [`TURN`] until each has had [`WINDOW`], so that every thread count is timed through
/// the same moments of the machine: on a shared host one thread's rate changed threefold
/// between consecutive 20 ms samples, which a ratio of samples taken apart carries. A turn
/// is long against waking a pool's idle workers at its start (tens of microseconds).
fn rays_per_s(
    pools: &[rayon::ThreadPool],
    c: &dyn RayCast,
    poses: &[Pose2],
    beams: &[f64],
    out: &mut [f32],
) -> Vec<f64> {
    let mut spent = vec![Duration::ZERO; pools.len()];
    let mut calls = vec![0u64; pools.len()];
    while spent.iter().any(|&s| s < WINDOW) {
        for (pool, (spent, calls)) in pools.iter().zip(spent.iter_mut().zip(&mut calls)) {
            // Timed on the pool's thread, so that handing the closure over is not counted.
            let (e, n) = pool.install(|| {
                let t0 = Instant::now();
                let mut n = 0u64;
                loop {
                    c.cast_batch(poses, beams, out);
                    n += 1;
                    let e = t0.elapsed();
                    if e >= TURN {
                        return (e, n);
                    }
                }
            });
            *spent += e;
            *calls += n;
        }
    }
    spent
        .iter()
        .zip(&calls)
        .map(|(s, &n)| n as f64 * out.len() as f64 / s.as_secs_f64())
        .collect()
}

/// Errors of one backend against the reference, in cells.
struct ErrorStats {
    mean: f64,
    p95: f64,
    p99: f64,
    max: f64,
    frac_over_max: f64,
}

impl ErrorStats {
    fn new(reference: &[f32], got: &[f32], cell_m: f64, max_range_m: f64) -> Self {
        let mut errs: Vec<f64> = reference
            .iter()
            .zip(got)
            .map(|(&r, &g)| (f64::from(g) - f64::from(r)).abs() / cell_m)
            .collect();
        let over = reference
            .iter()
            .zip(got)
            .filter(|&(&r, &g)| f64::from(g) >= max_range_m && f64::from(r) <= max_range_m - cell_m)
            .count();
        errs.sort_by(f64::total_cmp);
        let n = errs.len().max(1);
        let q = |p: f64| {
            errs.get(((errs.len().saturating_sub(1)) as f64 * p) as usize)
                .copied()
                .unwrap_or(0.0)
        };
        Self {
            mean: errs.iter().sum::<f64>() / n as f64,
            p95: q(0.95),
            p99: q(0.99),
            max: errs.last().copied().unwrap_or(0.0),
            frac_over_max: over as f64 / n as f64,
        }
    }
}

/// The median of `num[i] / den[i]`: the speedup of one configuration over another from
/// samples timed in pairs.
fn paired_speedup(num: &[f64], den: &[f64]) -> f64 {
    let ratios: Vec<f64> = num.iter().zip(den).map(|(n, d)| n / d).collect();
    median(&ratios)
}

/// The largest of the samples (rates: the fastest repetition).
fn best(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Resident set size of this process, bytes (0 where /proc is not available).
fn rss_bytes() -> i64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<i64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

fn print_raycast_table(results: &[RaycastResult]) {
    let m = |x: f64| format!("{:.1}M", x / 1e6);
    println!(
        "| backend | threads | exact | build s | heap MiB | RSS+ MiB | random rays/s | filter rays/s | global rays/s | speedup filter / global | err mean / p95 / p99 / max px | over max |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        println!(
            "| {} | {} | {} | {:.3} | {:.1} | {:.1} | {} | {} | {} | {:.2} / {:.2} | {:.3} / {:.2} / {:.2} / {:.1} | {:.4} |",
            r.backend,
            r.threads,
            if r.exact { "yes" } else { "no" },
            r.build_s,
            r.heap_bytes as f64 / 1048576.0,
            r.rss_delta_bytes as f64 / 1048576.0,
            m(r.rays_per_s_random),
            m(r.rays_per_s_filter),
            m(r.rays_per_s_filter_global),
            r.filter_speedup,
            r.filter_global_speedup,
            r.err_mean_px,
            r.err_p95_px,
            r.err_p99_px,
            r.err_max_px,
            r.frac_over_max_range
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_is_the_fastest_sample() {
        assert_eq!(best(&[2.0, 5.0, 3.0]), 5.0);
        assert!(best(&[]).is_nan());
    }

    #[test]
    fn paired_speedup_ignores_a_change_of_speed_between_repetitions() {
        // The machine triples its speed after the second repetition for one thread and
        // after the third for two: the ratio of the medians (19 / 30) says two threads
        // are slower, while four of the five pairs timed together say 1.9×.
        let one = [10.0, 10.0, 30.0, 30.0, 30.0];
        let two = [19.0, 19.0, 19.0, 57.0, 57.0];
        assert!(median(&two) / median(&one) < 0.7);
        assert!((paired_speedup(&two, &one) - 1.9).abs() < 1e-12);
        assert_eq!(paired_speedup(&one, &one), 1.0);
    }
}
