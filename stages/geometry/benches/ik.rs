//! Criterion benches of the IK (release, one thread), per pose over 256
//! seeded random in-limit configurations: all branches of a 6R pose for
//! each closed-form kind and the 1-D search (issue 14: <= 20 us for the
//! closed forms), built as `IkSolution`s (`ik::solve`) and with the
//! whole-turn copies enumerated, each visited (`ik::solve_lazy`); one
//! redundant-joint sample of a 7-axis arm (<= 50 us) and its whole default grid. The URDF robots come from
//! `../shared/datasets/robots` (skipped, with a line, when absent).
//!
//! Times are the bench thread's CPU time (clock_gettime(CLOCK_THREAD_CPUTIME_ID)),
//! not wall time: on this 2-core machine shared by several builds the wall
//! clock counts the time the thread waits for a core.
//!
//! cargo bench -p spindle-geometry --bench ik

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spindle_geometry::urdf::{load, UrdfOptions};
use spindle_geometry::{fk, ik, RobotModel};

/// CPU time of the calling thread.
struct ThreadCpu;

fn thread_cpu_ns() -> u64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns() - start
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &Nanoseconds
    }
}

/// Nanoseconds shown in us or ms.
struct Nanoseconds;

impl ValueFormatter for Nanoseconds {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical < 1e6 {
            (1e-3, "us cpu")
        } else {
            (1e-6, "ms cpu")
        };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }
    fn scale_throughputs(&self, _typical: f64, _throughput: &Throughput, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v = 1e9 / *v);
        "per cpu s"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn urdf(folder: &str, file: &str) -> Option<RobotModel> {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/datasets/robots")).join(folder);
    let Ok(xml) = std::fs::read_to_string(root.join(file)) else {
        eprintln!("skipped {folder}: {} not found", root.display());
        return None;
    };
    let resolver = |name: &str| std::fs::read(root.join(name)).map_err(|e| e.to_string());
    load(&xml, file, &resolver, &UrdfOptions::default())
        .ok()
        .map(|i| i.model)
}

/// A spherical wrist on a skewed arm: no closed form, solved by the 1-D search.
fn skewed_arm() -> RobotModel {
    RobotModel::from_toml(include_str!("../tests/data/skewed_arm.toml"), "skewed_arm.toml").unwrap()
}

fn poses(model: &RobotModel, seed: u64) -> Vec<(Vec<f64>, Isometry3<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..256)
        .map(|_| {
            let q: Vec<f64> = model
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits[0]..=j.limits[1]))
                .collect();
            let pose = fk::fk_tool(model, &q).unwrap();
            (q, pose)
        })
        .collect()
}

fn bench(c: &mut Criterion<ThreadCpu>) {
    let mut six: Vec<(String, RobotModel)> = vec![
        ("viper_s650 (DH)".into(), RobotModel::shipped("viper_s650").unwrap()),
        ("skewed (DH)".into(), skewed_arm()),
        (
            "ur5e (DH, +-170 deg)".into(),
            RobotModel::from_toml(include_str!("../tests/data/ur5e_dh.toml"), "ur5e_dh.toml").unwrap(),
        ),
    ];
    for (folder, file) in [
        ("ur5e", "ur5e.urdf"),
        ("kuka_kr120r2500pro", "kr120r2500pro.urdf"),
        ("abb_irb2400_12_155", "irb2400_12_155.urdf"),
    ] {
        six.extend(urdf(folder, file).map(|m| (folder.to_string(), m)));
    }
    let mut g = c.benchmark_group("ik_all_branches");
    for (name, model) in &six {
        let cases = poses(model, 1);
        let mut i = 0;
        let id = format!("{name} [{}]", ik::solver(model).kind.name());
        g.bench_function(id, |b| {
            b.iter(|| {
                i = (i + 1) % cases.len();
                black_box(ik::solve(model, black_box(&cases[i].1)).ok())
            })
        });
    }
    g.finish();
    // The same solves with the whole-turn copies enumerated, not built: every copy is visited.
    let mut g = c.benchmark_group("ik_all_branches_lazy");
    for (name, model) in &six {
        let cases = poses(model, 1);
        let mut i = 0;
        let id = format!("{name} [{}]", ik::solver(model).kind.name());
        g.bench_function(id, |b| {
            b.iter(|| {
                i = (i + 1) % cases.len();
                let mut sum = 0.0;
                if let Ok(s) = ik::solve_lazy(model, black_box(&cases[i].1)) {
                    s.for_each(|q, _| sum += q[0]);
                }
                black_box(sum)
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("ik_7_axis");
    for (folder, file) in [
        ("kuka_lbr_iiwa_14_r820", "lbr_iiwa_14_r820.urdf"),
        ("franka_panda", "panda.urdf"),
    ] {
        let Some(model) = urdf(folder, file) else { continue };
        let (j, grid) = ik::redundant_grid(&model).unwrap();
        let cases = poses(&model, 2);
        let mut i = 0;
        g.bench_function(format!("{folder} one sample"), |b| {
            b.iter(|| {
                i = (i + 1) % cases.len();
                let (q, pose) = &cases[i];
                black_box(ik::solve_samples(&model, black_box(pose), &[q[j]]).ok())
            })
        });
        g.bench_function(format!("{folder} grid of {}", grid.len()), |b| {
            b.iter(|| {
                i = (i + 1) % cases.len();
                black_box(ik::solve(&model, black_box(&cases[i].1)).ok())
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpu).warm_up_time(Duration::from_millis(300)).measurement_time(Duration::from_secs(2)).sample_size(30);
    targets = bench
}
criterion_main!(benches);
