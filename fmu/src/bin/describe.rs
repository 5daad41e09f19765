//! `tspvc-fmu-describe MODEL`: prints the `modelDescription.xml` of `tspvc_controller` or `panda_plant`,
//! generated from the model's variable table (the packaging step writes it into the FMU).
//! `tspvc-fmu-describe --guid MODEL` prints only the GUID.

use std::process::ExitCode;
use tspvc_fmu::controller::ControllerFmu;
use tspvc_fmu::plant::PlantFmu;
use tspvc_fmu::xml;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (guid_only, name) = match args.as_slice() {
        [m] => (false, m.as_str()),
        [flag, m] if flag == "--guid" => (true, m.as_str()),
        _ => {
            eprintln!("usage: tspvc-fmu-describe [--guid] tspvc_controller|panda_plant");
            return ExitCode::from(2);
        }
    };
    let text = match (name, guid_only) {
        ("tspvc_controller", false) => xml::model_description::<ControllerFmu>(),
        ("tspvc_controller", true) => xml::guid::<ControllerFmu>(),
        ("panda_plant", false) => xml::model_description::<PlantFmu>(),
        ("panda_plant", true) => xml::guid::<PlantFmu>(),
        (other, _) => {
            eprintln!(
                "tspvc-fmu-describe: unknown model \"{other}\" (tspvc_controller or panda_plant)"
            );
            return ExitCode::from(2);
        }
    };
    if guid_only {
        println!("{text}");
    } else {
        print!("{text}");
    }
    ExitCode::SUCCESS
}
