//! The generic layer on a toy model, through the same generic functions the exports call: the state
//! machine table (every function in every state), variable-level set rules, the panic guard, strings and
//! FMU states.

use super::api;
use super::types::*;
use super::{Instance, State};
use crate::model::{Ctx, FmuModel, ModelInfo, StepOk};
use crate::variables::*;
use crate::xml;
use std::ffi::{CStr, CString};
use std::ptr;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum K {
    Gain,
    Mode,
    Label,
    Flag,
    Tune,
    U,
    Y,
    Twice,
}

#[derive(Clone, Debug)]
struct Toy {
    gain: f64,
    mode: i32,
    label: String,
    flag: bool,
    tune: f64,
    u: f64,
    y: f64,
}

impl FmuModel for Toy {
    type Key = K;

    fn info() -> ModelInfo {
        ModelInfo {
            model_identifier: "toy",
            model_name: "toy",
            description: "a toy model of the layer's tests",
            variable_step: true,
            default_start: 0.0,
            default_stop: 1.0,
            default_step: 0.1,
        }
    }

    fn variables() -> Vec<Variable<K>> {
        let mut t = Table::new();
        t.real("gain", K::Gain, PARAMETER, Some(2.0), "gain")
            .integer("mode", K::Mode, PARAMETER, Some(1), "mode")
            .string("label", K::Label, PARAMETER, Some("a"), "label")
            .boolean("flag", K::Flag, PARAMETER, Some(false), "flag")
            .real(
                "tune",
                K::Tune,
                Attrs::new(Causality::Parameter, Variability::Tunable),
                Some(0.0),
                "tunable",
            )
            .real("u", K::U, INPUT, Some(0.0), "input")
            .real("y", K::Y, OUTPUT, None, "output")
            .real("twice", K::Twice, CALCULATED, None, "2 gain");
        t.build()
    }

    fn new() -> Self {
        Toy {
            gain: 2.0,
            mode: 1,
            label: "a".into(),
            flag: false,
            tune: 0.0,
            u: 0.0,
            y: 0.0,
        }
    }

    fn get_real(&mut self, key: K, _ctx: &Ctx) -> Result<f64, String> {
        Ok(match key {
            K::Gain => self.gain,
            K::Tune => self.tune,
            K::U => self.u,
            K::Y => self.y,
            K::Twice => 2.0 * self.gain,
            other => return Err(format!("{other:?}")),
        })
    }

    fn set_real(&mut self, key: K, v: f64, _ctx: &Ctx) -> Result<(), String> {
        match key {
            K::Gain => self.gain = v,
            K::Tune => self.tune = v,
            K::U => self.u = v,
            other => return Err(format!("{other:?}")),
        }
        Ok(())
    }

    fn get_integer(&mut self, _key: K, _ctx: &Ctx) -> Result<i32, String> {
        Ok(self.mode)
    }

    fn set_integer(&mut self, _key: K, v: i32, _ctx: &Ctx) -> Result<(), String> {
        self.mode = v;
        Ok(())
    }

    fn get_boolean(&mut self, _key: K, _ctx: &Ctx) -> Result<bool, String> {
        Ok(self.flag)
    }

    fn set_boolean(&mut self, _key: K, v: bool, _ctx: &Ctx) -> Result<(), String> {
        self.flag = v;
        Ok(())
    }

    fn get_string(&mut self, _key: K, _ctx: &Ctx) -> Result<String, String> {
        Ok(self.label.clone())
    }

    fn set_string(&mut self, _key: K, v: &str, _ctx: &Ctx) -> Result<(), String> {
        self.label = v.to_owned();
        Ok(())
    }

    fn initialize(&mut self, _ctx: &Ctx) -> Result<(), String> {
        if self.gain < 0.0 {
            return Err("negative gain".into());
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, _h: f64, _ctx: &Ctx) -> Result<StepOk, String> {
        if self.u == 13.0 {
            panic!("unlucky input at t = {t}");
        }
        if self.u == 7.0 {
            return Ok(StepOk::Warning("seven".into()));
        }
        self.y = self.gain * self.u + self.tune;
        Ok(StepOk::Ok)
    }
}

// Value references of the toy (positions in its table).
const GAIN: u32 = 0;
const MODE: u32 = 1;
const LABEL: u32 = 2;
const TUNE: u32 = 4;
const U: u32 = 5;
const Y: u32 = 6;
const TWICE: u32 = 7;

struct Toy1(fmi2Component);

impl Toy1 {
    fn new() -> Toy1 {
        let guid = CString::new(xml::guid::<Toy>()).unwrap();
        let f = fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: ptr::null_mut(),
        };
        let c = unsafe {
            api::instantiate::<Toy>(
                c"toy".as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                ptr::null(),
                &f,
                0,
                0,
            )
        };
        assert!(!c.is_null());
        Toy1(c)
    }

    fn in_state(s: State) -> Toy1 {
        let t = Toy1::new();
        unsafe {
            match s {
                State::Instantiated => {}
                State::InitializationMode => {
                    assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK)
                }
                State::StepComplete => {
                    assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK);
                    assert_eq!(api::exit_initialization_mode::<Toy>(t.0), fmi2OK);
                }
                State::Terminated => {
                    assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK);
                    assert_eq!(api::exit_initialization_mode::<Toy>(t.0), fmi2OK);
                    assert_eq!(api::terminate::<Toy>(t.0), fmi2OK);
                }
                State::Error => assert_eq!(api::do_step::<Toy>(t.0, 0.0, 0.1, 0), fmi2Error),
            }
        }
        assert_eq!(t.state(), s);
        t
    }

    fn state(&self) -> State {
        unsafe { Instance::<Toy>::from_ptr(self.0) }
            .unwrap()
            .core
            .state
    }

    fn set_real(&self, vr: u32, v: f64) -> fmi2Status {
        unsafe { api::set_real::<Toy>(self.0, &vr, 1, &v) }
    }

    fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        let s = unsafe { api::get_real::<Toy>(self.0, &vr, 1, &mut v) };
        (s, v)
    }
}

impl Drop for Toy1 {
    fn drop(&mut self) {
        unsafe { api::free_instance::<Toy>(self.0) }
    }
}

const STATES: [State; 5] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::Terminated,
    State::Error,
];

type Call = fn(&Toy1) -> fmi2Status;

#[test]
fn every_function_in_every_state_follows_the_table() {
    use State::*;
    let table: Vec<(&str, Call, Vec<State>)> = vec![
        (
            "fmi2SetDebugLogging",
            |t| unsafe { api::set_debug_logging::<Toy>(t.0, 1, 0, ptr::null()) },
            STATES.to_vec(),
        ),
        (
            "fmi2SetupExperiment",
            |t| unsafe { api::setup_experiment::<Toy>(t.0, 0, 0.0, 0.0, 0, 0.0) },
            vec![Instantiated],
        ),
        (
            "fmi2EnterInitializationMode",
            |t| unsafe { api::enter_initialization_mode::<Toy>(t.0) },
            vec![Instantiated],
        ),
        (
            "fmi2ExitInitializationMode",
            |t| unsafe { api::exit_initialization_mode::<Toy>(t.0) },
            vec![InitializationMode],
        ),
        (
            "fmi2Terminate",
            |t| unsafe { api::terminate::<Toy>(t.0) },
            vec![StepComplete],
        ),
        (
            "fmi2Reset",
            |t| unsafe { api::reset::<Toy>(t.0) },
            STATES.to_vec(),
        ),
        (
            "fmi2DoStep",
            |t| unsafe { api::do_step::<Toy>(t.0, 0.0, 0.1, 0) },
            vec![StepComplete],
        ),
        (
            "fmi2GetReal",
            |t| t.get_real(U).0,
            vec![InitializationMode, StepComplete, Terminated, Error],
        ),
        (
            "fmi2SetReal",
            |t| t.set_real(U, 1.0),
            vec![Instantiated, InitializationMode, StepComplete],
        ),
        (
            "fmi2GetFMUstate",
            |t| unsafe {
                let mut s = ptr::null_mut();
                let r = api::get_fmu_state::<Toy>(t.0, &mut s);
                if r == fmi2OK {
                    assert_eq!(api::free_fmu_state::<Toy>(t.0, &mut s), fmi2OK);
                }
                r
            },
            STATES.to_vec(),
        ),
        (
            "fmi2GetRealStatus",
            |t| unsafe {
                let mut v = 0.0;
                api::get_real_status::<Toy>(t.0, fmi2LastSuccessfulTime, &mut v)
            },
            vec![StepComplete, Terminated],
        ),
        (
            "fmi2CancelStep",
            |t| unsafe { api::cancel_step::<Toy>(t.0) },
            vec![],
        ),
        (
            "fmi2GetDirectionalDerivative",
            |t| unsafe { api::get_directional_derivative::<Toy>(t.0) },
            vec![],
        ),
    ];
    for (name, call, allowed) in &table {
        for s in STATES {
            let t = Toy1::in_state(s);
            let r = call(&t);
            if allowed.contains(&s) {
                assert_eq!(r, fmi2OK, "{name} in {s:?}");
            } else {
                assert_eq!(r, fmi2Error, "{name} in {s:?}");
                assert_eq!(
                    t.state(),
                    Error,
                    "{name} in {s:?} leaves the instance in Error"
                );
            }
        }
    }
    // The transitions.
    let t = Toy1::new();
    unsafe {
        assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK);
        assert_eq!(t.state(), InitializationMode);
        assert_eq!(api::exit_initialization_mode::<Toy>(t.0), fmi2OK);
        assert_eq!(t.state(), StepComplete);
        assert_eq!(api::do_step::<Toy>(t.0, 0.0, 0.1, 0), fmi2OK);
        assert_eq!(t.state(), StepComplete);
        assert_eq!(api::terminate::<Toy>(t.0), fmi2OK);
        assert_eq!(t.state(), Terminated);
        assert_eq!(api::reset::<Toy>(t.0), fmi2OK);
        assert_eq!(t.state(), Instantiated);
    }
}

#[test]
fn variables_are_settable_by_causality_variability_and_state() {
    let t = Toy1::in_state(State::StepComplete);
    assert_eq!(t.set_real(U, 3.0), fmi2OK);
    assert_eq!(
        t.set_real(TUNE, 1.0),
        fmi2OK,
        "tunable parameters may be set in stepComplete"
    );
    assert_eq!(unsafe { api::do_step::<Toy>(t.0, 0.0, 0.1, 0) }, fmi2OK);
    assert_eq!(t.get_real(Y), (fmi2OK, 7.0));
    assert_eq!(
        t.set_real(GAIN, 1.0),
        fmi2Error,
        "a fixed parameter after initialisation"
    );
    for vr in [Y, TWICE] {
        let t = Toy1::new();
        assert_eq!(
            t.set_real(vr, 1.0),
            fmi2Error,
            "outputs and calculated parameters"
        );
    }
    let t = Toy1::new();
    assert_eq!(t.set_real(U, f64::NAN), fmi2Error);
    let t = Toy1::new();
    assert_eq!(t.set_real(MODE, 1.0), fmi2Error, "type mismatch");
    let t = Toy1::new();
    assert_eq!(t.set_real(99, 1.0), fmi2Error, "unknown value reference");
    let t = Toy1::new();
    assert_eq!(
        unsafe { api::set_real::<Toy>(t.0, ptr::null(), 0, ptr::null()) },
        fmi2OK
    );
    let t = Toy1::in_state(State::InitializationMode);
    assert_eq!(t.get_real(TWICE), (fmi2OK, 4.0));
}

#[test]
fn a_panic_in_the_model_is_an_error_not_a_crash_and_reset_recovers() {
    let t = Toy1::in_state(State::StepComplete);
    assert_eq!(t.set_real(U, 13.0), fmi2OK);
    assert_eq!(unsafe { api::do_step::<Toy>(t.0, 0.0, 0.1, 0) }, fmi2Error);
    assert_eq!(t.state(), State::Error);
    unsafe {
        assert_eq!(api::reset::<Toy>(t.0), fmi2OK);
        assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK);
        assert_eq!(api::exit_initialization_mode::<Toy>(t.0), fmi2OK);
        assert_eq!(api::do_step::<Toy>(t.0, 0.0, 0.1, 0), fmi2OK);
    }
    // A warning is a status, not a state change.
    assert_eq!(t.set_real(U, 7.0), fmi2OK);
    assert_eq!(
        unsafe { api::do_step::<Toy>(t.0, 0.1, 0.1, 0) },
        fmi2Warning
    );
    assert_eq!(t.state(), State::StepComplete);
    // An error of initialize() is reported as such.
    let t = Toy1::new();
    assert_eq!(t.set_real(GAIN, -1.0), fmi2OK);
    unsafe {
        assert_eq!(api::enter_initialization_mode::<Toy>(t.0), fmi2OK);
        assert_eq!(api::exit_initialization_mode::<Toy>(t.0), fmi2Error);
    }
}

#[test]
fn strings_are_copied_in_and_buffered_per_instance() {
    let (a, b) = (Toy1::new(), Toy1::new());
    let text = CString::new("first % value").unwrap();
    let p = text.as_ptr();
    assert_eq!(
        unsafe { api::set_string::<Toy>(a.0, &LABEL, 1, &p) },
        fmi2OK
    );
    drop(text); // the FMU copied it
    unsafe {
        assert_eq!(api::enter_initialization_mode::<Toy>(a.0), fmi2OK);
        assert_eq!(api::enter_initialization_mode::<Toy>(b.0), fmi2OK);
        let (mut pa, mut pb) = (ptr::null(), ptr::null());
        assert_eq!(api::get_string::<Toy>(a.0, &LABEL, 1, &mut pa), fmi2OK);
        assert_eq!(api::get_string::<Toy>(b.0, &LABEL, 1, &mut pb), fmi2OK);
        assert_eq!(CStr::from_ptr(pa).to_str().unwrap(), "first % value");
        assert_eq!(CStr::from_ptr(pb).to_str().unwrap(), "a");
        let mut m = 0;
        assert_eq!(api::get_integer::<Toy>(a.0, &MODE, 1, &mut m), fmi2OK);
        assert_eq!(m, 1);
    }
}

#[test]
fn an_fmu_state_saves_and_restores_everything_but_the_logger() {
    let t = Toy1::in_state(State::StepComplete);
    let mut s = ptr::null_mut();
    assert_eq!(t.set_real(U, 1.0), fmi2OK);
    unsafe {
        assert_eq!(api::do_step::<Toy>(t.0, 0.0, 0.1, 0), fmi2OK);
        assert_eq!(api::get_fmu_state::<Toy>(t.0, &mut s), fmi2OK);
        assert_eq!(t.set_real(U, 5.0), fmi2OK);
        assert_eq!(api::do_step::<Toy>(t.0, 0.1, 0.1, 0), fmi2OK);
        assert_eq!(t.get_real(Y), (fmi2OK, 10.0));
        assert_eq!(api::terminate::<Toy>(t.0), fmi2OK);
        assert_eq!(api::set_fmu_state::<Toy>(t.0, s), fmi2OK);
        assert_eq!(t.state(), State::StepComplete);
        assert_eq!(t.get_real(Y), (fmi2OK, 2.0));
        // The time is restored: the next step starts at 0.1.
        assert_eq!(api::do_step::<Toy>(t.0, 0.1, 0.1, 0), fmi2OK);
        assert_eq!(api::free_fmu_state::<Toy>(t.0, &mut s), fmi2OK);
        assert!(s.is_null());
        assert_eq!(
            api::free_fmu_state::<Toy>(t.0, &mut s),
            fmi2OK,
            "freeing NULL is a no-op"
        );
    }
}

#[test]
fn instantiate_checks_its_arguments() {
    let guid = CString::new(xml::guid::<Toy>()).unwrap();
    let f = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: ptr::null_mut(),
    };
    let mk = |name: &CStr, ty, guid: &CStr, res: Option<&CStr>| unsafe {
        api::instantiate::<Toy>(
            name.as_ptr(),
            ty,
            guid.as_ptr(),
            res.map_or(ptr::null(), |r| r.as_ptr()),
            &f,
            0,
            0,
        )
    };
    assert!(mk(c"", fmi2CoSimulation, &guid, None).is_null());
    assert!(mk(c"x", fmi2ModelExchange, &guid, None).is_null());
    assert!(mk(c"x", fmi2CoSimulation, c"{wrong}", None).is_null());
    assert!(mk(c"x", fmi2CoSimulation, &guid, Some(c"ftp://x/y")).is_null());
    let ok = mk(
        c"x",
        fmi2CoSimulation,
        &guid,
        Some(c"file:///tmp/some%20dir/resources"),
    );
    assert!(!ok.is_null());
    let inst = unsafe { Instance::<Toy>::from_ptr(ok) }.unwrap();
    assert_eq!(
        inst.resources.as_deref(),
        Some(std::path::Path::new("/tmp/some dir/resources"))
    );
    unsafe { api::free_instance::<Toy>(ok) };
    assert!(unsafe {
        api::instantiate::<Toy>(
            c"x".as_ptr(),
            1,
            guid.as_ptr(),
            ptr::null(),
            ptr::null(),
            0,
            0,
        )
    }
    .is_null());
}

#[test]
fn the_toy_xml_has_the_generated_structure() {
    let x = xml::model_description::<Toy>();
    assert!(x.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription"));
    assert!(x.contains("<Outputs>\n      <Unknown index=\"7\" dependencies=\"\"/>\n    </Outputs>"));
    assert!(
        x.contains("<InitialUnknowns>\n      <Unknown index=\"7\"/>\n      <Unknown index=\"8\"/>")
    );
    assert!(x.contains("<String start=\"a\"/>") && x.contains("<Boolean start=\"false\"/>"));
    assert!(x.contains("causality=\"parameter\" variability=\"tunable\""));
    assert!(
        !x.contains("<UnitDefinitions>"),
        "no units used, no empty list"
    );
    assert!(x.contains(&format!("guid=\"{}\"", xml::guid::<Toy>())));
}
