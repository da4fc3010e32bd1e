//! Ray casting: the expected range of a beam from a pose in the map.
//!
//! Semantics (../CONTRACT.md), shared by every backend:
//! - a wall's surface is the boundary of its cell; the exact range is the distance from
//!   the ray origin to where the ray **enters** the first blocking cell (0 if the origin
//!   is inside one);
//! - blocking cells are the occupied ones, plus the unknown ones when
//!   [`RayCastConfig::unknown_blocks`] is set (by default unknown is free, as RangeLibc);
//! - leaving the grid through its border returns `max_range_m`; so does an origin outside
//!   the grid, a non-finite origin or angle, and any range beyond `max_range_m` (results
//!   are clamped to `[0, max_range_m]`);
//! - a max range that is not finite and positive is an error when the caster is built.
//!
//! Backends (each module states its memory, build cost and error model):
//!
//! | backend | module | error model |
//! |---|---|---|
//! | [`ExactCaster`] | [`exact`] | the reference (Amanatides–Woo in f64) |
//! | [`Bresenham`] | [`bresenham`] | approximate: 8-connected cells, may slip through diagonal gaps |
//! | [`RayMarching`] | [`marching`] | approximate: RangeLibc's sphere tracing on the EDT |
//! | [`MarchExact`] | [`march_exact`] | exact: conservative EDT steps + exact finish (the default) |
//! | [`Cddt`] (plain and pruned) | [`cddt`] | approximate: Walsh & Karaman's compressed directional distance transform |
//! | [`Lut`] | [`lut`] | approximate: range per (cell, heading bin), u16 |
//! | [`Facet`] | [`facet`] | approximate with a tested bound (p95 ≤ 1 cell, p99 ≤ 2): range table read as wall facets + exact fallback (ours) |
//! | [`ConeStep`] | [`cone_step`] | exact: per-cell, per-direction conservative jumps + exact finish (ours) |
//!
//! Every backend works in the grid frame ([`frame`]): a query is transformed once, and in
//! a batch the heading's sine and cosine are taken once per pose.
//!
//! # The fast exact backend: designs measured
//! Issue 4 asks for an exact backend at ≥ 50 M rays/s on one thread in the filter pattern
//! (MIT basement, tight cloud of 4000 × 61), p95 ≤ 1 and p99 ≤ 2 cells. [`Facet`] with
//! its exact casts by row spans (below) gives 51.2–60.8 M in six runs of the
//! acceptance script (peer PCDDT 17.7–22.7 M), and 26.4–48.4 M in eight more at
//! moments when the peer's PCDDT fell to 11.0–18.3 M: 1.9–3.5× the peer's PCDDT in
//! each, where the bar is 2.27× the figure for it. Before them, on the 2-core
//! sandbox (AMD EPYC, Zen 5), built with `-C target-cpu=native` as the RangeLibc
//! comparison is (`scripts/acceptance/raycast_vs_rangelibc.sh`, medians of 3 rounds, a
//! loaded host): [`MarchExact`] 14.8 M, [`ConeStep`] 11.9 M, [`Facet`] 45.4 M (rounds
//! 47.5 / 45.4 / 42.7; p95 0.12 / p99 0.25 cells, 51.7 MiB, build 1.81 s; two more runs
//! of the script that day, more loaded, 41.1 and 41.8 M; later runs, peer PCDDT at 18.9
//! and 19.4 M, gave 41.8 M, rounds 39.7 / 44.3 / 41.8, build 1.76 s, and with the 1 m
//! table margin 43.0 M, rounds 43.2 / 39.4 / 43.0, build 1.63 s, 39.4 MiB); alone on a
//! calmer host the bench gave Facet 48.7–53.2 M: then the bar held only when the host
//! was calm. Before the three changes landed then (below) Facet gave 31.4 M in that
//! script, and 30.1–38.3 M beside them in paired bench runs. Designs tried:
//! - Lanes (rotated occupancy bitmaps per heading bin, a word of 64 slots per read, exact
//!   finish): exact, 12–13 M on an older host where MarchExact gave 9.4 M; its cost was the
//!   per-ray instruction count, not memory.
//! - Facet with its checks removed (table read and facet intersection only): about the
//!   bar on that older host (49–52 M against Facet's 15 M), with p95 1.2 and p99 7 cells,
//!   so its validation is what costs.
//! - Wavefront marching: MarchExact's jumps and traversal as branch-free steps over a
//!   chunk's rays in structure-of-arrays passes (f32 relative to the origin cell, the hit
//!   distance redone in f64, near-corner crossings recast), so that the loop over rays
//!   becomes AVX-512 with gathers. Exact; 24.6–27.9 M native, but 21.4 M at `x86-64-v4`
//!   (MarchExact 18.9 M in that run) and 7.5 M at `x86-64-v3` (an f64 version gave 6.5 M
//!   in the default build, without gathers). Per ray on the tight cloud: about 14 step
//!   slots (20 ns), compaction between passes 10 ns, set-up 6 ns. A gain that needs an
//!   AVX-512 build (or runtime dispatch, which is `unsafe`) and stays at half the bar.
//! - Bounds from the gap between cell squares (the EDT of the blocking cells grown by
//!   their eight neighbours, up to √2 − 1 cells larger than `EDT − √2`): exact, but no
//!   measurable gain (MarchExact 17.2 / 16.9 M before, 17.4 / 16.9 M after;
//!   `sextant localize` on the Spielberg sim bag 4.5–4.6 s either way).
//! - Facet's costs, taken apart (variants with a step removed, same runs, on Facet with
//!   the edge traversal continued from its pause, see below: 26 ns per ray, 38 M): the
//!   table read and intersection alone 9.4 ns (106 M, but p95 15 cells); the two
//!   confirming grid reads about 6.6 ns, the short refining traversal 4.2 ns, the
//!   continued traversal across an edge 5.7 ns.
//! - Trusted facets (now in [`Facet`]): a flag per wedge in the table entry's low bit, set
//!   by the build when the facet's line is the wall's boundary to ±0.5 cells along the
//!   wedge over all the stretch that rays from the block can meet (checked every 0.5
//!   cells); such rays skip the grid reads. 36.6 M against Facet's 32.9 M, errors
//!   unchanged, build 0.5 → 1.1 s. With the edge traversal continued from its pause
//!   instead of a new cast, about 1.3× Facet (45 M; the continuation alone 38 M, Facet
//!   34 M, in paired runs), but on ACES's specks p99 went 4.6 → 7.4 cells; one confirming
//!   read instead of two, or a wider one, 46–49 M with p99 1.4–1.8 cells.
//!   Splitting the wedges whose edge rays meet different surfaces into four (15 MB more)
//!   added about 9 % at p99 1.7–1.9 cells and a 2.4–2.9 s build. A branch-free fast path
//!   over groups of 16 beams, the rest cast after: LLVM did not vectorise it (no gathers
//!   in the native build), 16 M against 24 M in paired runs on a loaded host. Not kept:
//!   short of the bar, and each step spends Facet's error margin or its build time.
//! - Where Facet's time went, by ablation (a step replaced by a constant answer; paired
//!   runs of the bench's tight cloud, Facet at 28.3 M): without the exact casts 35.5 M,
//!   without the traversal at an edge (and the casts it ended in) 40.6 M, without the
//!   refining traversal 32.2 M. The 6.4 % of rays at an edge cost about 160 ns each: a
//!   32-crossing traversal that, once past the near surface, ended in a new exact cast.
//!   Landed: edge rays go straight to an exact cast, and a batch defers every exact cast
//!   of a pose to MarchExact's interleaved lanes (+8 %; errors only shrink), with the
//!   trusted facets +22 % (30.1 → 36.7 M, medians of 5 paired runs; the global spread
//!   15.5 → 17.6 M), ACES p99 4.56 → 2.80 cells, the basement's unchanged. Not kept:
//!   starting the deferred casts of edge rays where the near surface can begin (a further
//!   9 %, but basement p99 0.25 → 1.07 cells and ACES 22.5: an edge is where a feature
//!   inside the wedge is likeliest); 144 bins (+10 %, 47 MiB; the bin count is the one the
//!   other table backends get); 224 or 448 bins, which the budget gives 4-cell blocks
//!   (+14 % / +24 %, p99 3.1 / 6.4 cells).
//! - Where the landed Facet's work goes (callgrind with branch simulation, default build,
//!   the tight cloud): 327 instructions and 1.9 mispredicted branches per ray. The exact
//!   casts of the 7.4 % of rays at an edge or unconfirmed take 36 % of the instructions
//!   and 61 % of the mispredictions, about 1600 instructions each: such a ray passes a
//!   corner, where the free-distance bounds are 0 and the march goes cell by cell. Ways
//!   to spare them, none faster (medians of 5 paired native runs on a loaded host):
//!   - Finer wedges: an edge wedge split into four again, the sub-wedge read as a
//!     facet (22.8 against 22.8 M). It settles 2.98 of the 6.42 % of rays at an edge,
//!     the cheaper ones; the exact casts' instructions fall by a third, but the
//!     sub-wedge reads and their refining traversals cost nearly as much (2.4 % fewer
//!     instructions in all), and the global spread's p99 went 0.25 → 1.04 cells. An
//!     edge is a matter of parallax: a corner 2 m away moves by d / r ≈ 0.035 rad
//!     between the block's point and an origin d = 1.4 cells from it, more than a
//!     quarter wedge (0.014 rad), so a finer table at the block's point cannot tell which
//!     side of the corner the ray passes.
//!   - Locating the entry by grid reads every half cell along the ray, with the exact
//!     boundary crossing between the last free and the first blocking read, in place of
//!     the refining traversal and before the cast of an edge ray (which finds the near
//!     surface for a quarter of them): 24.7 against 25.2 M, 400 instructions per ray,
//!     global p99 1.14 cells.
//!   - The corner itself: the build places where an edge wedge's near surface ends (four
//!     bisection steps of exact casts), and a query takes the side of that corner the
//!     ray passes, then the facet of the neighbouring wedge on that side (31.5 against
//!     32.3 M, global spread 12.6 against 15.2 M, its p99 0.25 → 0.34 cells, build
//!     2.1 s). Of the 6.4 % of rays at
//!     an edge it settles 1.9 %: 2.2 % pass within 0.75 cells of the corner, and for 1.9 %
//!     the neighbouring wedge is an edge too (short or grazing surfaces).
//!
//!   Casting them with [`ConeStep`] instead of MarchExact's lanes: 31.5 against 32.7 M
//!   (the global spread 10.3 against 15.3 M), 13 MiB more. Instruction counts mislead
//!   here: callgrind runs the default build, in which MarchExact's lanes are far slower
//!   than natively (the same corner variant: 26.4 against about 18 M there).
//! - Landed last (each the bench's tight cloud, medians of paired native runs, the same
//!   answers unless said): a batch in three passes per chunk of 16 poses (table reads,
//!   then confirmations, then the chunk's exact casts together through MarchExact's
//!   lanes, where a pose's few left lanes idle: 35.5 against 30.3 M); the table pass
//!   over a pose's beams as arrays, branch-free, so that it vectorises (38.7 against
//!   35.3 M, equal up to float rounding); and bins raised from the 112 asked for to as
//!   many as the table budget holds at the same block side, at most 160 (159 on the
//!   basement, 51.7 MiB: 53.2 against 38.3 M in one bench run, errors unchanged), with a
//!   block's bin edges cast through the lanes so that the build stays under 2 s.
//!   Ablation after them (a pass replaced by nothing, at 112 bins): the table pass alone
//!   about 9 ns per ray, the confirmations 3.7 ns, the exact casts 8.4 ns (about 112 ns
//!   for each of the 7.5 % of rays they take). Tried then, not kept:
//!   - Starting the deferred casts at the cloud's shared free distance (`CloudHint`):
//!     no gain (the tight cloud is a metre wide).
//!   - The refining traversal with a fixed count of branch-free crossings: slower (32
//!     against 37 M).
//!   - An exact free start per edge wedge (the tube bound of `tube_free_cells` over the
//!     block and wedge, 70.6 of the 91.7 cells to the nearer hit on average): +4 % on
//!     the tight cloud, none on the global spread, for 17 MB and 0.25 s of build.
//!   - Confirming the facet of a wedge with a jump by the two grid reads (a wall seen at
//!     a steep slant): it settles 2.2 % of the rays, but the cheap ones (their exact
//!     casts end at a near wall), so no measurable gain (42.6 against 42.2 M); wrong by
//!     more than 2 cells for 0.03–0.06 % of rays.
//!   - Casting an edge ray exactly only to 3.5–16 cells past the nearer hit, then
//!     reading the table from there: the table settles only half of them from there
//!     (the ray is at an edge again), and the rest pay twice (35 against 41 M).
//!   - A 56 MiB table (183 bins): no gain (49.5 against 49.2 M), build 1.92 s.
//! - Where the time goes at 159 bins (variants switched inside one process, alternating
//!   with the landed code 30 times, 3 batches each: the same binary against itself gives
//!   1.002): the table pass about 8 ns per ray (pose set-up 1, rays, bins and table reads
//!   3.7, intersection 1.7, sorting the answers 1.5), the confirmations 4.7 ns, the exact
//!   casts 9.4 ns, about 150 ns for each of the 6.3 % of rays they take. Of those, a jump
//!   between the edge rays sends 3.5 % (the tight cloud runs 1.15× faster with them
//!   answered for free) and one edge ray at max range 2.0 % (1.11×; for two thirds of
//!   them the other edge ray's wall simply crosses the max-range circle). Tried then,
//!   none kept:
//!   - Taking an edge ray's near surface from the neighbouring wedge beyond the nearer
//!     edge ray, its end by four grid reads, and its far surface from the wedge beyond
//!     the farther: only 1.5 of the 5.5 % settle (for 60 % the neighbour is an edge too),
//!     0.99× tight, 1.01× global, and the global spread's p99 0.25 → 1.27 cells.
//!   - The answers sorted without branches (three index lists): 0.96–0.99×. The two
//!     entries of a wedge made adjacent (each row repeats edge 0 at its end) and read
//!     without bounds checks: 1.005×. Eight, six and two lanes for the exact casts
//!     instead of four: 0.997, 1.007 and 0.945×. A trusted facet within a cell instead of
//!     half: 1.6 % of the rays skip their confirmation, no measurable gain. The refining
//!     traversal from one cell before the intersection (6 crossings): 1.4 % more exact
//!     casts.
//!   - The poses taken in the order of their blocks: 1.03× tight, 1.06–1.08× global,
//!     before the cost of sorting them in the batch.
//!   - 200 bins, which the 1 m table margin leaves room for (48.3 MiB): 1.03× tight,
//!     1.00× global, build 2.3 s.
//! - Landed since (the same in-process A/B): the table's ranges reaching past max range,
//!   so that a wall crossing the max-range circle inside a wedge is a facet (exact casts
//!   6.29 → 5.70 % of the tight cloud's rays, 1.02× tight, 1.01× global, build +3 %); the
//!   wedge code in f32 (1.024× tight, 1.004× global); and origins near a wall checked
//!   against the blocking cells around them (0.95–0.97× tight with one slab test per
//!   cell, 0.98× with one per run of cells in a row, for p99 332 → 1.2 px on nav2's
//!   warehouse and 1.56 → 1.09 on Freiburg 079). The acceptance script
//!   then gave Facet 42.4 M (rounds 43.5 / 27.6 / 42.4, peer PCDDT 20.1 M) before the
//!   near-wall check and 40.5 M after it (41.4 / 36.1 / 40.5, peer PCDDT 19.5 M, build
//!   1.60 s, p95 0.11 / p99 0.24 cells), and with the near-wall runs 39.6 M (42.6 /
//!   39.6 / 35.6, peer PCDDT 14.8 M on a host loaded enough to put the build at 1.85 s);
//!   paired bench runs of the binaries before and after this session's three changes
//!   gave 46.4 against 45.5 M (medians of 3). Tried, none kept:
//!   - A looser jump test (`SLOPE_TOL` 6, 8, 12 instead of 4): 1.045, 1.06 and 1.09×
//!     tight with the basement's errors unchanged, but Freiburg 079's map-wide p99 1.99 →
//!     2.7, 3.1 and 3.4 cells (and ACES 3.0 → 3.6, 4.0, 4.4): the gain is steep wedges'
//!     rays going to the grid's confirmation instead of an exact cast, and some of those
//!     confirmations pass at a corner. Accepting the steep wedges only where trusted:
//!     no gain (0.998×).
//!   - A second, wider confirmation (±0.75 cells) before the refining traversal: 1.009×
//!     tight, 1.026× global, but global p95 0.11 → 0.45 and p99 0.25 → 0.75 cells.
//!   - MarchExact's `MIN_JUMP` 1, 3 or 4 for the deferred casts: 0.994–0.999×.
//!   - For origins near a wall: every ray cast exactly (0.80× tight; p99 on the
//!     warehouse 0.03 px), a traversal of 6 crossings from the origin (0.93×; 0.22 px),
//!     the same only for origins beside a blocking cell (0.96×; 0.25 px), and a 5 × 5
//!     window instead of 7 × 7 (0.98×; 2.5 px).
//! - Landed next (the same in-process A/B, the same answers): the traversal tests each
//!   crossing's byte once (1.02× tight), the lanes end on a whole count of cells (about
//!   1.01×), and a facet's confirmation tests the grid's edges once (1.01–1.02×). The
//!   acceptance script then gave Facet 39.3 M (rounds 39.3 / 32.2 / 39.9, peer PCDDT
//!   21.3 M, rounds 21.3 / 14.3 / 21.5; build 1.77 s, p95 0.11 / p99 0.24 cells) on a
//!   host loaded enough that the same binary ran 25–41 M in the bench within minutes;
//!   a second run gave 41.3 M (41.3 / 43.8 / 33.5, peer PCDDT 20.0 M, build 1.70 s).
//!   Ablation then: with the deferred exact casts left out the tight cloud ran 1.7×
//!   faster (65.8 against 39.0 M), so they take about 40 % of the time for the 6–11 %
//!   of rays they get (five tight clouds: about 15 jumps and 11 crossings per cast).
//!   Tried, none kept:
//!   - The traversal's crossing without branches (selects for the x or y step):
//!     0.86×; the branch on the axis is mostly predicted.
//!   - The deferred casts sorted by heading before the lanes: 0.95×.
//!   - The deferred casts by wavefront marching (the design above, as Facet's third
//!     pass, i32 bounds for the gathers, 6.8 MB more): the same answers, 0.3 % of the
//!     rays recast in f64 (a crossing within 10⁻⁵ of a tie, a jump onto a wall). With
//!     chunks of 16 poses (about 60 rays a wave, 35 on average per pass) 0.88×; with
//!     64 or 256, 0.92–1.01× in-process and 1.01–1.11× in separate runs, the global
//!     spread 0.84× (64): small waves run much of their steps in the scalar remainder,
//!     and the i32 bounds likely leave the cache (not measured).
//! - Landed next: the exact casts of [`Facet`] by **row spans** (`span.rs`): the cells
//!   a ray crosses in one grid row are consecutive columns, so one 64-bit read of a
//!   row-major occupancy bitmap (column-major for a ray nearer the y axis) tests a row's
//!   whole span, from the free distance of the origin's cell on. The same answers to
//!   the bit; 1.17–1.33× tight, 1.16–1.22× global (in-process A/B, 30 alternations);
//!   on the same 13 692 rays of a tight cloud about half the time per ray of
//!   MarchExact's lanes (76 against 141 ns), which stay ahead only for rays of more
//!   than about 30 rows. Cast in the pass that settles each ray, not deferred to a
//!   chunk's later pass: another 1.02–1.05×. Paired bench runs of the binaries before
//!   and after, alternated: 44.1 / 30.8 / 33.6 against 59.9 / 41.6 / 61.4 M (global
//!   17.7 / 13.8 / 18.7 against 22.7 / 17.6 / 25.0 M). Tried with it, not kept: a scan
//!   capped at 8, 16 or 32 rows that hands the ray on to MarchExact's lanes from where
//!   it stopped (0.87, 0.94, 0.97×); the refining traversal as a span scan (0.98×
//!   tight, 1.01× global); the scan from the origin instead of its cell's free distance
//!   (0.96–0.98×); one loop for every direction, without branches on it (about 10 %
//!   slower per row than one loop per direction). The acceptance script then gave
//!   Facet 60.8 M (rounds 60.8 / 63.5 / 59.2, peer PCDDT 22.7 M; build 1.46 s,
//!   39.6 MiB, p95 0.11 / p99 0.24 cells) and, in a second run, 60.7 M (60.7 / 63.3 /
//!   58.1, peer PCDDT 21.2 M; build 1.60 s). After the span scan's edge-case fixes
//!   (the same answers, 0.99–1.01× in-process), on a host loaded enough that the
//!   peer's figures fell by a fifth to a third: 53.9 M (peer PCDDT 17.7 M, build
//!   1.85 s) and 35.9 M (peer PCDDT 14.8 M, build 2.10 s, over the 2 s bar).
//!   For [`MarchExact`] (the default) the scan does not pay in general (in-process
//!   A/B, three clouds each, the same answers): cast alone from the origin cell's free
//!   distance it gave 1.19–1.43× on the basement at 10 m, but 0.42–0.91× on Spielberg
//!   and Monza at 30 m, whose long open rays are what the jumps do best; inside the
//!   lanes, in place of the near-wall traversal (2, 4 or 8 rows, then jumping on),
//!   0.72–1.04×.
//! - Two threads over one, and what limits it on the 2-core sandbox (a KVM guest on a
//!   shared host). In one process, the modes alternated 30 times on the tight cloud:
//!   Facet through the batch's rayon split 1.76–1.95×, and two plain threads each
//!   casting half the poses with no synchronisation at all 1.90–2.06× (LUT 1.44–2.03×),
//!   so the split cost about 5 %, and the rest, as far as these tests tell, is the
//!   host's shared memory system (independent threads lose it too). Plain compute
//!   scales 2.0× there (integer and AVX-512 loops, one process per vCPU), random reads
//!   over 8 MiB did not always (one of two processes 40 % slower). One thread's rate of
//!   the same work changed threefold between consecutive 20 ms samples, which is why
//!   `sextant bench raycast` gives the thread counts turns within each sample and
//!   reports the median of paired ratios. The acceptance script's step then gave, on the
//!   tight cloud, 1.51–1.84×, 1.61–1.91× and 1.66–1.98× in three runs (Facet 1.77,
//!   1.61, 1.77); the earlier design of the bench, in four runs, 0.92–1.88× (Facet
//!   1.38–1.73×). Part of the split's cost was its jobs: rayon cut a batch into four
//!   and a job again only when stolen, so that a vCPU the host took away held up to a
//!   quarter of the batch. Jobs of at most [`frame::JOB_CHUNKS`] chunks took two threads
//!   over one from 1.43 to 1.80× (Facet) and 1.13 to 1.50× (LUT) at such moments, and
//!   were better or equal in 9 of 9 comparisons (in-process A/B, 30 alternations each).

pub mod bresenham;
pub mod cddt;
mod cells;
pub mod cone_step;
pub mod exact;
pub mod facet;
pub mod frame;
pub mod lut;
pub mod march_exact;
pub mod marching;
mod span;

pub use bresenham::Bresenham;
pub use cddt::Cddt;
pub use cone_step::ConeStep;
pub use exact::ExactCaster;
pub use facet::Facet;
pub use lut::Lut;
pub use march_exact::MarchExact;
pub use marching::RayMarching;

use crate::geom::{Point2, Pose2};
use crate::map::OccupancyGrid;
use rayon::prelude::*;

/// Heading bins of the table backends unless told otherwise (RangeLibc's particle filter
/// uses 112).
pub const DEFAULT_THETA_BINS: usize = 112;

/// The most heading bins a table backend accepts.
pub const MAX_THETA_BINS: usize = 4096;

/// Errors from building a ray caster.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum RayCastError {
    /// max range must be finite, > 0 and at most [`MAX_RANGE_M`].
    #[error("max_range_m must be > 0 and <= {MAX_RANGE_M}, got {0:e}")]
    BadMaxRange(f64),
    /// The heading bin count of a table backend is out of range.
    #[error("theta_bins must be in 2..={MAX_THETA_BINS}, got {0}")]
    BadThetaBins(usize),
    /// The map holds more wall positions than CDDT's 32-bit offsets address.
    #[error("CDDT needs {0} wall positions, more than its 32-bit offsets address")]
    TooManyWalls(usize),
}

/// What every backend is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayCastConfig {
    /// Maximum range, metres. By default 10 m.
    pub max_range_m: f64,
    /// Treat unknown cells as walls. By default false (unknown is free).
    pub unknown_blocks: bool,
}

impl Default for RayCastConfig {
    fn default() -> Self {
        Self {
            max_range_m: 10.0,
            unknown_blocks: false,
        }
    }
}

/// The longest max range, metres (100 km; the table backends' fixed-point ranges and
/// step counts lose their meaning far beyond any sensor's reach).
pub const MAX_RANGE_M: f64 = 1e5;

impl RayCastConfig {
    fn validate(&self) -> Result<(), RayCastError> {
        if self.max_range_m > 0.0 && self.max_range_m <= MAX_RANGE_M {
            Ok(())
        } else {
            Err(RayCastError::BadMaxRange(self.max_range_m))
        }
    }
}

fn validate_bins(theta_bins: usize) -> Result<(), RayCastError> {
    if (2..=MAX_THETA_BINS).contains(&theta_bins) {
        Ok(())
    } else {
        Err(RayCastError::BadThetaBins(theta_bins))
    }
}

/// Settings that only some backends use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BuildOptions {
    /// Heading bins over 2π of the table backends (CDDT, LUT, ConeStep). By default
    /// [`DEFAULT_THETA_BINS`].
    pub theta_bins: usize,
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            theta_bins: DEFAULT_THETA_BINS,
        }
    }
}

/// The backends a config can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Backend {
    /// [`ExactCaster`].
    Exact,
    /// [`Bresenham`].
    Bresenham,
    /// [`RayMarching`].
    RayMarching,
    /// [`MarchExact`]. The default: exact, no table to build (0.1–0.3 s on the shared maps
    /// against ConeStep's 0.7–0.9 s), and with the tracking cloud's shared start
    /// ([`frame`]'s `CloudHint`) the cheapest exact one on the shared sim bags.
    #[default]
    MarchExact,
    /// [`Cddt`].
    Cddt,
    /// [`Cddt`], pruned.
    PrunedCddt,
    /// [`Lut`].
    Lut,
    /// [`ConeStep`]: exact; faster than MarchExact where rays run along walls from spread
    /// clouds (the basement in the bench's filter patterns), at a larger build.
    ConeStep,
    /// [`Facet`]: faster, within a cell of the reference at p95 and two at p99 on maps of
    /// continuous walls; isolated specks (GMapping maps) can slip between its edge rays.
    Facet,
}

impl Backend {
    /// Every backend, in a fixed order.
    pub const ALL: [Backend; 9] = [
        Backend::Exact,
        Backend::Bresenham,
        Backend::RayMarching,
        Backend::MarchExact,
        Backend::Cddt,
        Backend::PrunedCddt,
        Backend::Lut,
        Backend::ConeStep,
        Backend::Facet,
    ];

    /// The name used in configs and benchmark output.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Exact => "exact",
            Backend::Bresenham => "bresenham",
            Backend::RayMarching => "ray_marching",
            Backend::MarchExact => "march_exact",
            Backend::Cddt => "cddt",
            Backend::PrunedCddt => "pcddt",
            Backend::Lut => "lut",
            Backend::ConeStep => "cone_step",
            Backend::Facet => "facet",
        }
    }

    /// Parses [`Self::name`].
    pub fn from_name(name: &str) -> Option<Backend> {
        Backend::ALL.into_iter().find(|b| b.name() == name)
    }

    /// Whether it returns the reference's ranges (up to float rounding).
    pub fn is_exact(self) -> bool {
        matches!(
            self,
            Backend::Exact | Backend::MarchExact | Backend::ConeStep
        )
    }

    /// Builds this backend for a grid with the default [`BuildOptions`].
    pub fn build(
        self,
        grid: &OccupancyGrid,
        config: RayCastConfig,
    ) -> Result<Box<dyn RayCast>, RayCastError> {
        self.build_with(grid, config, BuildOptions::default())
    }

    /// Builds this backend for a grid.
    pub fn build_with(
        self,
        grid: &OccupancyGrid,
        config: RayCastConfig,
        options: BuildOptions,
    ) -> Result<Box<dyn RayCast>, RayCastError> {
        Ok(match self {
            Backend::Exact => Box::new(ExactCaster::new(grid, config)?),
            Backend::Bresenham => Box::new(Bresenham::new(grid, config)?),
            Backend::RayMarching => Box::new(RayMarching::new(grid, config)?),
            Backend::MarchExact => Box::new(MarchExact::new(grid, config)?),
            Backend::Cddt => Box::new(Cddt::new(grid, config, options.theta_bins, false)?),
            Backend::PrunedCddt => Box::new(Cddt::new(grid, config, options.theta_bins, true)?),
            Backend::Lut => Box::new(Lut::new(grid, config, options.theta_bins)?),
            Backend::ConeStep => Box::new(ConeStep::with_bins(grid, config, options.theta_bins)?),
            Backend::Facet => Box::new(Facet::new(grid, config, options.theta_bins)?),
        })
    }
}

/// A ray caster over one map.
pub trait RayCast: Send + Sync {
    /// Backend name.
    fn name(&self) -> &'static str;

    /// The max range it clamps to, metres.
    fn max_range_m(&self) -> f64;

    /// Heap bytes owned by its data structures.
    fn heap_bytes(&self) -> usize;

    /// Range in metres from `origin` (map frame) along heading `angle_rad` (map frame),
    /// in `[0, max_range_m]`.
    fn cast(&self, origin: Point2, angle_rad: f64) -> f64;

    /// The filter pattern: for each laser pose `i` (map frame) and each beam angle `j`
    /// (laser frame), writes the range to `out[i * beam_angles.len() + j]`, in metres.
    /// Parallel over chunks of [`frame::BATCH_CHUNK`] poses (at most [`frame::JOB_CHUNKS`]
    /// to a rayon job); the result does not depend on the thread count. A pose or beam
    /// that is not finite, or a pose outside the grid, gives max range.
    ///
    /// # Panics
    /// If `out.len() != laser_poses.len() * beam_angles_rad.len()`.
    fn cast_batch(&self, laser_poses: &[Pose2], beam_angles_rad: &[f64], out: &mut [f32]) {
        let k = beam_angles_rad.len();
        assert_eq!(
            out.len(),
            laser_poses.len() * k,
            "out must hold poses × beams"
        );
        if k == 0 {
            return;
        }
        out.par_chunks_mut(frame::BATCH_CHUNK * k)
            .zip(laser_poses.par_chunks(frame::BATCH_CHUNK))
            .with_max_len(frame::job_chunks())
            .for_each(|(o, poses)| {
                for (pose, row) in poses.iter().zip(o.chunks_mut(k)) {
                    let origin = pose.translation();
                    for (a, r) in beam_angles_rad.iter().zip(row.iter_mut()) {
                        *r = self.cast(origin, pose.theta + a) as f32;
                    }
                }
            });
    }
}

#[cfg(test)]
pub(crate) mod testing;

#[cfg(test)]
mod tests;
