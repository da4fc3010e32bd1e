//! Criterion benches of the filter's hot paths on a generated floor plan (30 × 20 m at
//! 0.05 m, seed 7): batched ray casting in the filter pattern (4000 particles around one
//! pose, σ 0.5 m / 0.4 rad, 61 beams over 270°) for each backend, and one full filter
//! step (motion, casting, beam table, resampling), and the correlative global search of
//! sensor resetting and global localization (one 61-beam scan over the whole plan).
//! `cargo bench -p sextant-sim`.
//!
//! Speed is reported by these benches and by `sextant bench`, never by timed tests.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use sextant::filter::{FilterConfig, ParticleFilter};
use sextant::global_search::{GlobalSearch, GlobalSearchConfig};
use sextant::map::FreeSpace;
use sextant::models::beam::{BeamModelParams, BeamTable};
use sextant::models::likelihood_field::{LikelihoodField, LikelihoodFieldParams};
use sextant::models::motion::{MotionModel, OdomStep};
use sextant::raycast::{Backend, ExactCaster, RayCast, RayCastConfig};
use sextant::{OccupancyGrid, Pose2};
use sextant_sim::floorplan::{FloorPlanConfig, generate_floorplan};
use std::hint::black_box;

const PARTICLES: usize = 4000;
const BEAMS: usize = 61;

fn plan() -> OccupancyGrid {
    generate_floorplan(&FloorPlanConfig::default(), 7)
        .expect("the default floor plan config is valid")
        .grid
}

/// A free pose of the plan's ring corridor (its first route point).
fn centre_pose() -> Pose2 {
    let plan = generate_floorplan(&FloorPlanConfig::default(), 7).expect("valid config");
    let p = plan.route[0];
    Pose2::new(p.x_m, p.y_m, 0.3)
}

fn tight_cloud(centre: Pose2) -> Vec<Pose2> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let (xy, th) = (
        Normal::new(0.0, 0.5).unwrap(),
        Normal::new(0.0, 0.4).unwrap(),
    );
    (0..PARTICLES)
        .map(|_| {
            Pose2::new(
                centre.x + xy.sample(&mut rng),
                centre.y + xy.sample(&mut rng),
                centre.theta + th.sample(&mut rng),
            )
        })
        .collect()
}

fn beam_angles() -> Vec<f64> {
    let fov = 270f64.to_radians();
    (0..BEAMS)
        .map(|j| -fov / 2.0 + fov * j as f64 / (BEAMS - 1) as f64)
        .collect()
}

fn raycast(c: &mut Criterion) {
    let grid = plan();
    let poses = tight_cloud(centre_pose());
    let beams = beam_angles();
    let mut out = vec![0f32; poses.len() * beams.len()];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut group = c.benchmark_group("cast_batch_tight_cloud_1_thread");
    group.throughput(Throughput::Elements((poses.len() * beams.len()) as u64));
    group.sample_size(20);
    for backend in Backend::ALL {
        let caster = backend
            .build(&grid, RayCastConfig::default())
            .expect("every backend builds on the plan");
        group.bench_function(BenchmarkId::from_parameter(backend.name()), |b| {
            b.iter(|| pool.install(|| caster.cast_batch(black_box(&poses), &beams, &mut out)))
        });
    }
    group.finish();
}

fn filter_step(c: &mut Criterion) {
    let grid = plan();
    let truth = centre_pose();
    let beams = beam_angles();
    let config = RayCastConfig::default();
    let exact = ExactCaster::new(&grid, config).expect("valid config");
    let cell_m = grid.geometry().resolution_m();
    let table = BeamTable::new(
        &BeamModelParams::seed_report(),
        BeamTable::default_width(config.max_range_m, cell_m),
        cell_m,
    )
    .expect("valid beam model");
    let measured: Vec<usize> = beams
        .iter()
        .map(|&a| table.cell_of_range(exact.cast(truth.translation(), truth.theta + a)))
        .collect();
    let step = OdomStep {
        dt_s: 0.025,
        speed_mps: 1.0,
        yaw_rate_rps: 0.1,
        delta: Pose2::new(0.025, 0.0, 0.0025),
    };
    let model = MotionModel::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut group = c.benchmark_group("filter_step_4000x61_1_thread");
    group.sample_size(20);
    for backend in [Backend::Lut, Backend::Facet, Backend::ConeStep] {
        let caster: Box<dyn RayCast> = backend.build(&grid, config).expect("builds");
        let mut filter = ParticleFilter::new(
            FilterConfig {
                particles: PARTICLES,
                beams: BEAMS,
                ..FilterConfig::default()
            },
            1,
        );
        filter.init_gaussian(truth, [0.5, 0.5, 0.4]);
        group.bench_function(BenchmarkId::from_parameter(backend.name()), |b| {
            b.iter(|| {
                pool.install(|| {
                    filter.predict(&model, &step);
                    filter.weigh(caster.as_ref(), &table, Pose2::IDENTITY, &beams, &measured);
                    filter.resample();
                })
            })
        });
    }
    group.finish();
}

fn global_search(c: &mut Criterion) {
    let grid = plan();
    let field =
        LikelihoodField::new(&grid, &LikelihoodFieldParams::default()).expect("the field builds");
    let search = GlobalSearch::new(
        &field,
        &FreeSpace::for_localization(&grid),
        GlobalSearchConfig::default(),
    );
    let exact = ExactCaster::new(&grid, RayCastConfig::default()).expect("builds");
    let laser = centre_pose();
    let angles = beam_angles();
    let ranges: Vec<f32> = angles
        .iter()
        .map(|a| exact.cast(laser.translation(), laser.theta + a) as f32)
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut group = c.benchmark_group("global_search_61_beams_1_thread");
    group.sample_size(10);
    group.bench_function("floorplan", |b| {
        b.iter(|| pool.install(|| black_box(search.search(&field, &angles, &ranges))))
    });
    group.finish();
}

criterion_group!(benches, raycast, filter_step, global_search);
criterion_main!(benches);
