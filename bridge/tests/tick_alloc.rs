//! The per-tick work of both nodes allocates nothing: the plant node's command check, step and state
//! encoding, and the controller node's input assembly, control law, clamp and command and diagnostics
//! encoding, in a closed loop of the paper's circle (the counting allocator counts this thread's
//! allocations). What is outside: zenoh's put, which takes an owned copy of each payload, and the MCAP
//! writer thread of `--record`.

use std::cell::Cell;
use std::sync::Arc;
use tspvc_bridge::nodes::controller::control::{PathOptions, PathTick};
use tspvc_bridge::nodes::controller::inputs::{Inbox, Inputs};
use tspvc_bridge::nodes::controller::outputs::Encoder;
use tspvc_bridge::nodes::plant::core::{Mode, PlantCore};
use tspvc_controller::controller::Controller;
use tspvc_controller::model::{Data, Model};
use tspvc_controller::paper;
use tspvc_controller::plan::PlanConfig;
use tspvc_controller::testing::{allocations, CountingAllocator};
use tspvc_plant_sim::plant::{Plant, PlantConfig};
use tspvc_plant_sim::run::{MetricsAccumulator, RunLimits};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Runs `f` and adds the allocations it made (on this thread) to `total`.
fn counted<T>(total: &Cell<usize>, f: impl FnOnce() -> T) -> T {
    let (n, r) = allocations(f);
    total.set(total.get() + n);
    r
}

/// The controller node's path tick of the built-in controller on `plan`, without recorder or CSV lines.
fn path_tick(
    plan: &Arc<tspvc_controller::plan::Plan>,
    cfg: &tspvc_controller::config::ControllerConfig,
    names: Vec<String>,
) -> PathTick {
    let law = Box::new(Controller::new(plan.clone(), cfg.clone()).unwrap());
    let acc = MetricsAccumulator::new(
        plan.model.limits,
        RunLimits::default(),
        plan.t_nom(),
        cfg.dt,
        cfg.settle_max_time,
    );
    let opts = PathOptions {
        recorder: None,
        lines: None,
        duration: None,
        dt: cfg.dt,
    };
    PathTick::new(law, plan.clone(), acc, Encoder::new(names), opts)
}

#[test]
fn the_ticks_of_both_nodes_do_not_allocate() {
    let nominal = Model::panda();
    let plan = Arc::new(paper::plan(&nominal, PlanConfig::default()).unwrap());
    // The robust PVC: its observer runs in the tick, its load identification between two ticks.
    let cfg = tspvc_controller::config::ControllerConfig {
        pvc_mode: tspvc_controller::config::PvcMode::Robust,
        ..paper::controller_config(
            tspvc_controller::config::Nullspace::JointPath,
            true,
            Some(12.0),
        )
    };
    let plant = Plant::new(&nominal, PlantConfig::default(), plan.q_start()).unwrap();
    let mut core = PlantCore::new(plant, nominal.clone(), Mode::Lockstep, 5.0);
    let names = nominal.joint_names();
    let mut inputs = Inputs::new(names.clone(), true);
    let mut path = path_tick(&plan, &cfg, names);
    let (plant_allocs, controller_allocs) = (Cell::new(0), Cell::new(0));
    let mut data = Data::new();
    let mut ticks = 0;
    let mut finished = false;
    let mut identified = Vec::new();
    // The first tick warms up what is made lazily (the controller's start offset, stdout's buffer).
    for k in 0..4000 {
        // The transport: the plant's state as the controller node receives it (owned copies, as zenoh
        // delivers them).
        let state = core.state();
        let msgs = [
            Inbox::Joint(state.joint_states.to_vec()),
            Inbox::Pose(
                state.tcp_pose.to_vec(),
                Some(state.tcp_pose_attachment.to_vec()),
            ),
            Inbox::Twist(state.tcp_twist.to_vec()),
        ];
        core.published();
        let c = if k == 0 {
            &Cell::new(0)
        } else {
            &controller_allocs
        };
        let sample = counted(c, || {
            for m in &msgs {
                inputs.take(m);
            }
            inputs.complete(&plan.model, &mut data)
        })
        .expect("a complete state each tick");
        inputs.last = Some(sample.stamp);
        let out = counted(c, || path.tick(&sample)).expect("the tick succeeds");
        // Not a tick: the load identification's replanning, once, after the settle phase.
        if let Some(line) = path.between_ticks().expect("no abort") {
            identified.push(line);
        }
        let command = path.enc.encoded().0.to_vec();
        let p = if k == 0 { &Cell::new(0) } else { &plant_allocs };
        let (_, tau, age) = counted(p, || core.accept_command(&command)).expect("accepted");
        assert_eq!(age, 0);
        counted(p, || core.step(&tau)).unwrap();
        ticks += 1;
        if out.finished {
            finished = true;
            break;
        }
    }
    assert!(finished, "the path ended within {ticks} ticks");
    // The paper's plan on the 1.05 length model against the nominal plant: the fit runs once.
    assert_eq!(identified.len(), 1, "{identified:?}");
    assert!(
        identified[0].starts_with("load identified at rest"),
        "{identified:?}"
    );
    assert_eq!(inputs.c.malformed, 0);
    assert_eq!(core.c.commands, ticks);
    let (metrics, _, _) = path.finish();
    assert!(metrics.completed, "{metrics:?}");
    assert!(metrics.rmse_pos_mm < 5.0, "{metrics:?}");
    assert_eq!(
        controller_allocs.get(),
        0,
        "the controller node's tick allocated over {ticks} ticks"
    );
    assert_eq!(
        plant_allocs.get(),
        0,
        "the plant node's tick allocated over {ticks} ticks"
    );
}

/// The realtime nodes' 1 kHz threads: the controller reads the state from its lock-free slots, the plant
/// applies the robot's rules to the newest command in its slot, steps and hands the state to its
/// publisher thread; none of it allocates. (zenoh's callbacks, which copy into the slots, and the publisher
/// threads, which call zenoh, are outside.)
#[test]
fn the_realtime_threads_of_both_nodes_do_not_allocate() {
    use std::time::{Duration, Instant};
    use tspvc_bridge::nodes::controller::inputs::{Kind, SlotReader, Source, StateSlots};
    use tspvc_bridge::nodes::plant::realtime::{RtPlant, Shared};
    let nominal = Model::panda();
    let plan = Arc::new(paper::plan(&nominal, PlanConfig::default()).unwrap());
    let cfg = paper::controller_config(
        tspvc_controller::config::Nullspace::JointPath,
        true,
        Some(12.0),
    );
    let plant = Plant::new(&nominal, PlantConfig::default(), plan.q_start()).unwrap();
    let mut core = PlantCore::new(plant, nominal.clone(), Mode::Realtime, 5.0);
    let (mut rp, _events) = RtPlant::new(&mut core, Duration::from_millis(100), false);
    let shared = Shared::new();
    let names = nominal.joint_names();
    let slots = StateSlots::new();
    let reader = SlotReader::new(&slots);
    let mut inputs = Inputs::new(names.clone(), true);
    let mut path = path_tick(&plan, &cfg, names);
    let (plant_allocs, controller_allocs) = (Cell::new(0), Cell::new(0));
    let mut data = Data::new();
    rp.hand_off(&mut core, &shared);
    let mut ticks = 0;
    for k in 0..2000 {
        // zenoh's side: the state into the controller's slots.
        let s = core.state();
        slots.put(Kind::Joint, s.joint_states, b"");
        slots.put(Kind::Pose, s.tcp_pose, s.tcp_pose_attachment);
        slots.put(Kind::Twist, s.tcp_twist, b"");
        let c = if k < 2 {
            &Cell::new(0)
        } else {
            &controller_allocs
        };
        let sample = counted(c, || {
            reader.drain(&mut inputs);
            inputs.complete(&plan.model, &mut data)
        })
        .expect("a complete state each tick");
        inputs.last = Some(sample.stamp);
        let out = counted(c, || path.tick(&sample)).expect("the tick succeeds");
        path.between_ticks().expect("no abort");
        // zenoh's side: the command into the plant's slot.
        shared.command_arrived(path.enc.encoded().0);
        // The first command releases the safe command (an event on a channel that allocates once).
        let p = if k < 2 { &Cell::new(0) } else { &plant_allocs };
        counted(p, || rp.tick(&mut core, &shared, Instant::now())).unwrap();
        ticks += 1;
        if out.finished {
            break;
        }
    }
    assert!(rp.commanded());
    assert_eq!(rp.c.missed, 0, "every command answered the current state");
    assert_eq!(core.c.commands, ticks);
    assert_eq!(
        controller_allocs.get(),
        0,
        "the controller's 1 kHz thread allocated"
    );
    assert_eq!(plant_allocs.get(), 0, "the plant's 1 kHz thread allocated");
}
