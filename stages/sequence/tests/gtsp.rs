//! Configuration-consistent sequencing (issue 5, beyond the thesis): the GTSP
//! search on our own 50 tasks x 64 configurations case, and the measured
//! underestimate of the thesis' independent per-pair configuration choice.

use spindle_sequence::seed_cases::configuration_case;
use spindle_sequence::{configuration_gap, solve_gtsp, GtspSolution, SolveOptions};

fn consistent(p: &spindle_sequence::GtspProblem, s: &GtspSolution) {
    let m = p.sets().len();
    let mut seen = vec![false; m];
    for (&task, &cfg) in s.order.iter().zip(&s.configurations) {
        assert!(
            p.sets()[task].contains(&cfg),
            "configuration {cfg} is not one of task {task}'s"
        );
        assert!(!seen[task], "task {task} visited twice");
        seen[task] = true;
    }
    assert!(seen.iter().all(|&b| b));
    let recomputed: f64 = (0..m)
        .map(|i| p.costs().get(s.configurations[i], s.configurations[(i + 1) % m]))
        .sum();
    assert!((recomputed - s.length).abs() < 1e-9);
}

fn run(p: &spindle_sequence::GtspProblem, time_limit_s: f64, kicks: Option<u64>) -> (GtspSolution, f64) {
    let t0 = std::time::Instant::now();
    let s = solve_gtsp(
        p,
        &SolveOptions {
            time_limit_s,
            max_iterations: kicks,
            seed: 7,
            ..Default::default()
        },
    )
    .expect("solves");
    (s, t0.elapsed().as_secs_f64())
}

/// Deterministic, scaled-down form of the 5 s target (a fixed number of kicks against 20x as
/// many, on 20 tasks x 32 configurations); the full-size wall-clock check is ignored below.
#[test]
fn gtsp_short_run_within_1_percent_of_20x_longer_run() {
    let p = configuration_case(20, 8, 4, 20);
    let (short, short_s) = run(&p, 5.0, Some(500));
    let (long, long_s) = run(&p, 100.0, Some(10_000));
    consistent(&p, &short);
    consistent(&p, &long);
    let excess = short.length / long.length - 1.0;
    println!(
        "20x32 GTSP: {} kicks {:.4} s in {short_s:.2} s; {} kicks {:.4} s in {long_s:.2} s; excess {:.3} %",
        short.iterations,
        short.length,
        long.iterations,
        long.length,
        100.0 * excess
    );
    assert!(excess <= 0.01, "short run {:.3} % above the long one", 100.0 * excess);
}

/// The literal target, wall-clock: 5 s against 100 s.
/// Run: `CARGO_TARGET_DIR=/work/target-sequence cargo test -p spindle-sequence --release --test gtsp -- --ignored --nocapture`
#[test]
#[ignore = "takes 105 s"]
fn gtsp_50x64_5_s_against_100_s() {
    let p = configuration_case(50, 16, 4, 50);
    let (short, _) = run(&p, 5.0, None);
    let (long, _) = run(&p, 100.0, None);
    consistent(&p, &short);
    let excess = short.length / long.length - 1.0;
    println!(
        "5 s: {} ({} kicks); 100 s: {} ({} kicks); excess {:.3} %",
        short.length,
        short.iterations,
        long.length,
        long.iterations,
        100.0 * excess
    );
    assert!(excess <= 0.01);
}

#[test]
fn thesis_independent_choice_underestimates_the_executable_cycle() {
    let p = configuration_case(12, 8, 2, 3);
    let gap = configuration_gap(
        &p,
        &SolveOptions {
            time_limit_s: 4.0,
            max_iterations: Some(300),
            ..Default::default()
        },
    )
    .expect("solves");
    consistent(&p, &gap.consistent);
    println!(
        "thesis-style estimate {:.4} s, executable {:.4} s (underestimate {:.2} %), configuration-consistent tour {:.4} s",
        gap.thesis_length,
        gap.executable_length,
        100.0 * gap.underestimate_rel,
        gap.consistent.length
    );
    assert!(
        gap.thesis_length <= gap.executable_length + 1e-12,
        "independent minima are a relaxation"
    );
    assert!(
        gap.consistent.length <= gap.executable_length + 1e-12,
        "the GTSP search starts from the thesis order"
    );
    assert!(
        gap.consistent.length >= gap.thesis_length - 1e-12,
        "no consistent tour beats the relaxation"
    );
    assert!(
        gap.underestimate > 0.0,
        "posture penalties make independent choices inconsistent here"
    );
}
