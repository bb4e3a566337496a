//! Every ready scenario flown with the active-set QP path (the default) and with clarabel for
//! every QP (`[sim] qp_solver = "clarabel"`, which reproduces the results before the
//! active-set path bit for bit): the same contacts, arrivals and finiteness, and every
//! distance and error within the stated tolerance. The two differ only by clarabel's own
//! tolerance (~1e-8 per QP), which feedback over a whole flight amplifies — most in the
//! gusty `windy` scenario (formation error max 7 cm, rms 1.2 cm apart when measured).

mod common;

use quadswarm::mpc::QpSolver;
use quadswarm::prelude::*;

fn flown(name: &str, solver: QpSolver) -> Summary {
    let mut raw = common::scenario_file(name).source().clone();
    raw.sim.qp_solver = solver;
    let v = raw.validate().expect("still valid");
    let duration_s = (name == "swarm1000.toml").then_some(5.0);
    let options = SimOptions {
        duration_s,
        ..Default::default()
    };
    let mut sim = Simulation::new(&v, &options).expect("simulation builds");
    sim.run(None, |_, _| {});
    sim.summary()
}

fn close(name: &str, what: &str, a: f64, b: f64, tol: f64) {
    assert!(
        (a - b).abs() <= tol || (a.is_infinite() && a == b),
        "{name}: {what} {a} (active set) vs {b} (clarabel), tolerance {tol}"
    );
}

#[test]
fn active_set_and_clarabel_fly_every_scenario_alike() {
    let names = common::ready_scenarios();
    for name in &names {
        let a = flown(name, QpSolver::ActiveSet);
        let c = flown(name, QpSolver::Clarabel);
        assert_eq!(a.collisions, c.collisions, "{name}: contacts");
        assert_eq!(a.vehicles_at_goal, c.vehicles_at_goal, "{name}");
        assert_eq!(a.goal_reached, c.goal_reached, "{name}");
        assert_eq!(a.nonfinite_states, c.nonfinite_states, "{name}");
        assert_eq!(a.vehicles_lost, c.vehicles_lost, "{name}");
        let some = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
        let (da, dc) = (a.min_vehicle_distance_m, c.min_vehicle_distance_m);
        assert_eq!(da.is_some(), dc.is_some(), "{name}");
        close(name, "min distance", some(da), some(dc), 5e-3);
        let (oa, oc) = (a.min_obstacle_clearance_m, c.min_obstacle_clearance_m);
        assert_eq!(oa.is_some(), oc.is_some(), "{name}");
        close(name, "clearance", some(oa), some(oc), 5e-3);
        close(
            name,
            "formation rms",
            a.formation_error_rms_m,
            c.formation_error_rms_m,
            0.02,
        );
        close(
            name,
            "formation max",
            a.formation_error_max_m,
            c.formation_error_max_m,
            0.1,
        );
        close(
            name,
            "goal error",
            a.goal_error_max_m,
            c.goal_error_max_m,
            0.01,
        );
        close(name, "max tilt", a.max_tilt_deg, c.max_tilt_deg, 0.1);
        // The clarabel run answers no QP with the active set, the default run nearly all.
        assert_eq!(c.planner.qp_active_set + c.attitude_mpc.qp_active_set, 0);
        let asked = a.planner.qp_active_set + a.planner.qp_clarabel + a.planner.qp_rescued;
        assert!(
            a.planner.qp_rescued * 50 <= asked.max(1),
            "{name}: {:?}",
            a.planner
        );
        assert_eq!(a.planner.qp_clarabel, 0, "{name}");
    }
}
