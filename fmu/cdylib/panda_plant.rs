//! The shared object of `panda_plant.fmu`: the FMI 2.0 CS exports for the plant model.

type Model = tspvc_fmu::plant::PlantFmu;

mod exports;
