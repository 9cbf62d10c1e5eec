//! A rear wheel replays the front wheel's run one wheelbase behind (`Scenario::for_wheel`).

use tire_sim::{Scenario, Simulator, SurfaceKind};

/// Time and speed at the first sample on fresh snow.
fn first_snow(scenario: &Scenario) -> Option<(f64, f32)> {
    Simulator::new(scenario)
        .unwrap()
        .find(|s| s.surface == SurfaceKind::FreshSnow)
        .map(|s| (s.time_s, s.speed_mps))
}

#[test]
fn a_braking_rear_wheel_reaches_the_snow_at_the_front_wheels_speed_later() {
    let run = Scenario::paper_braking(35.0, 7).without_nuisance();
    let (t_front, v_front) = first_snow(&run.clone().for_wheel(0)).unwrap();
    let rear = run.clone().for_wheel(3);
    assert!(!rear.vehicle.load_transfer);
    let (t_rear, v_rear) = first_snow(&rear).expect("the rear wheel reaches the snow");
    let wheelbase_s = run.vehicle.wheelbase_m / (35.0 / 3.6);
    // Same road position of the brake point: the same speed there, the wheelbase later (at
    // the initial speed, since braking starts after the wheelbase is covered).
    assert!((v_rear - v_front).abs() < 0.01, "{v_rear} vs {v_front}");
    assert!(
        (t_rear - t_front - wheelbase_s).abs() < 2.0 / run.sample_rate_hz,
        "{t_rear} - {t_front} vs {wheelbase_s}"
    );
}

#[test]
fn a_constant_speed_rear_wheel_covers_the_front_wheels_road() {
    let run = Scenario::paper_constant(40.0, 3).without_nuisance();
    let rear = run.clone().for_wheel(2);
    let v = 40.0 / 3.6;
    let end_front = run.start_position_m + v * run.duration_s;
    let end_rear = rear.start_position_m + v * rear.duration_s;
    assert!((end_front - end_rear).abs() < 1e-9);
    assert_eq!(
        rear.start_position_m,
        run.start_position_m - run.vehicle.wheelbase_m
    );
    // Front wheels are the scenario itself.
    assert_eq!(
        run.clone().for_wheel(1).start_position_m,
        run.start_position_m
    );
}
