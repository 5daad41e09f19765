//! The approach move of the library against the simulated plant: it reaches the planned start under the
//! paper's model errors, inside every limit.

use tspvc_controller::approach::{Approach, ApproachConfig};
use tspvc_controller::model::{Data, Model, Vector7, NJ};
use tspvc_controller::paper;
use tspvc_plant_sim::plant::{Plant, PlantConfig};

#[test]
fn approach_reaches_the_start_inside_the_limits_under_model_error() {
    let nominal = Model::panda();
    let model = paper::controller_model(&nominal).unwrap();
    let q_to = Vector7::from([0.2093, 0.0861, -0.4769, -1.8881, 0.7930, 1.6600, -0.4723]);
    let q_from = nominal.ready;
    let mut data = Data::new();
    let mut a = Approach::plan(
        &model,
        &mut data,
        &q_from,
        &q_to,
        ApproachConfig::default(),
        1e-3,
    )
    .unwrap();
    let cfg = PlantConfig {
        mass_scale: 1.1,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&nominal, cfg, q_from).unwrap();
    let lim = model.limits;
    let mut done = false;
    for _ in 0..((a.duration + 3.0) / 1e-3) as usize {
        let m = plant.measure();
        let tick = a.step(&model, &mut data, &m);
        for i in 0..NJ {
            assert!(tick.tau[i] <= lim.tau_max[i] && tick.tau[i] >= lim.tau_min[i]);
            assert!(m.dq[i].abs() < lim.qd_max[i], "joint {} too fast", i + 1);
            assert!(m.q[i] > lim.q_min[i] && m.q[i] < lim.q_max[i]);
        }
        if tick.done {
            done = true;
            break;
        }
        plant.step(&tick.tau).unwrap();
    }
    assert!(done, "the approach did not settle");
    let err = (plant.q - q_to).amax();
    assert!(err < 2e-3, "residual {err} rad after {} ticks", a.ticks());
    assert!(plant.counters.saturated_steps == 0);
}
