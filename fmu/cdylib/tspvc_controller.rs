//! The shared object of `tspvc_controller.fmu`: the FMI 2.0 CS exports for the controller model.

type Model = tspvc_fmu::controller::ControllerFmu;

mod exports;
