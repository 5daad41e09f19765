//! The generic layer on a toy model, through the same generic functions the exports call: the state
//! machine table (every function in every state), variable-level set rules, the panic guard, strings and
//! FMU states.

use super::api;
use super::types::*;
use super::{Instance, State};
use crate::error::FmuError;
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
            description: "a toy model of the layer's tests",
            variable_step: true,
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

    fn get_real(&mut self, key: K, _ctx: &Ctx) -> Result<f64, FmuError> {
        Ok(match key {
            K::Gain => self.gain,
            K::Tune => self.tune,
            K::U => self.u,
            K::Y => self.y,
            K::Twice => 2.0 * self.gain,
            other => return Err(FmuError::not_of_type(other, "Real")),
        })
    }

    fn set_real(&mut self, key: K, v: f64, _ctx: &Ctx) -> Result<(), FmuError> {
        match key {
            K::Gain => self.gain = v,
            K::Tune => self.tune = v,
            K::U => self.u = v,
            other => return Err(FmuError::not_of_type(other, "Real")),
        }
        Ok(())
    }

    fn get_integer(&mut self, _key: K, _ctx: &Ctx) -> Result<i32, FmuError> {
        Ok(self.mode)
    }

    fn set_integer(&mut self, _key: K, v: i32, _ctx: &Ctx) -> Result<(), FmuError> {
        self.mode = v;
        Ok(())
    }

    fn get_boolean(&mut self, _key: K, _ctx: &Ctx) -> Result<bool, FmuError> {
        Ok(self.flag)
    }

    fn set_boolean(&mut self, _key: K, v: bool, _ctx: &Ctx) -> Result<(), FmuError> {
        self.flag = v;
        Ok(())
    }

    fn get_string(&mut self, _key: K, _ctx: &Ctx) -> Result<String, FmuError> {
        Ok(self.label.clone())
    }

    fn set_string(&mut self, _key: K, v: &str, _ctx: &Ctx) -> Result<(), FmuError> {
        self.label = v.to_owned();
        Ok(())
    }

    fn initialize(&mut self, _ctx: &Ctx) -> Result<(), FmuError> {
        if self.gain < 0.0 {
            return Err(FmuError::NotPositive {
                name: "gain",
                got: self.gain,
            });
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, _h: f64, _ctx: &Ctx) -> Result<StepOk, FmuError> {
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

/// Callbacks without a logger: the toy's messages are dropped.
const NO_CALLBACKS: fmi2CallbackFunctions = fmi2CallbackFunctions {
    logger: None,
    allocateMemory: None,
    freeMemory: None,
    stepFinished: None,
    componentEnvironment: ptr::null_mut(),
};

struct Toy1(fmi2Component);

impl Toy1 {
    fn new() -> Toy1 {
        let guid = CString::new(xml::guid::<Toy>()).unwrap();
        let f = NO_CALLBACKS;
        // SAFETY: valid NUL-terminated strings and callbacks for the duration of the call.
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
        let steps: &[Call] = match s {
            State::Instantiated => &[],
            State::InitializationMode => &[Toy1::enter],
            State::StepComplete => &[Toy1::enter, Toy1::exit],
            State::Terminated => &[Toy1::enter, Toy1::exit, Toy1::terminate],
            State::Error => {
                assert_eq!(t.step(0.0, 0.1), fmi2Error);
                &[]
            }
        };
        for f in steps {
            assert_eq!(f(&t), fmi2OK);
        }
        assert_eq!(t.state(), s);
        t
    }

    /// A function of the toy's API that takes only the component.
    fn call(&self, f: unsafe fn(fmi2Component) -> fmi2Status) -> fmi2Status {
        // SAFETY: `self.0` is a live instance of the toy, and `f` one of its API functions.
        unsafe { f(self.0) }
    }

    fn enter(&self) -> fmi2Status {
        self.call(api::enter_initialization_mode::<Toy>)
    }

    fn exit(&self) -> fmi2Status {
        self.call(api::exit_initialization_mode::<Toy>)
    }

    fn terminate(&self) -> fmi2Status {
        self.call(api::terminate::<Toy>)
    }

    fn reset(&self) -> fmi2Status {
        self.call(api::reset::<Toy>)
    }

    fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: a live instance; scalars only.
        unsafe { api::do_step::<Toy>(self.0, t, h, 0) }
    }

    fn state(&self) -> State {
        // SAFETY: a live instance of the toy, not otherwise borrowed during this call.
        unsafe { Instance::<Toy>::from_ptr(self.0) }
            .unwrap()
            .core
            .state
    }

    fn set_real(&self, vr: u32, v: f64) -> fmi2Status {
        // SAFETY: a live instance; one value reference and one value.
        unsafe { api::set_real::<Toy>(self.0, &vr, 1, &v) }
    }

    fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        // SAFETY: a live instance; one value reference and one writable value.
        let s = unsafe { api::get_real::<Toy>(self.0, &vr, 1, &mut v) };
        (s, v)
    }

    /// `fmi2GetFMUstate` into `s` (NULL or a state of this toy).
    fn get_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live instance; `s` is a writable place holding NULL or one of the toy's states.
        unsafe { api::get_fmu_state::<Toy>(self.0, s) }
    }

    fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live instance; the tests pass only states of the toy.
        unsafe { api::set_fmu_state::<Toy>(self.0, s) }
    }

    fn free_state(&self, s: &mut fmi2FMUstate) -> fmi2Status {
        // SAFETY: a live instance; `s` holds NULL or a state of the toy not yet freed.
        unsafe { api::free_fmu_state::<Toy>(self.0, s) }
    }
}

impl Drop for Toy1 {
    fn drop(&mut self) {
        // SAFETY: the instance of `Toy1::new`, freed once.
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
            // SAFETY: a live instance; no categories with a NULL list.
            |t| unsafe { api::set_debug_logging::<Toy>(t.0, 1, 0, ptr::null()) },
            STATES.to_vec(),
        ),
        (
            "fmi2SetupExperiment",
            // SAFETY: a live instance; scalars only.
            |t| unsafe { api::setup_experiment::<Toy>(t.0, 0, 0.0, 0.0, 0, 0.0) },
            vec![Instantiated],
        ),
        (
            "fmi2EnterInitializationMode",
            Toy1::enter,
            vec![Instantiated],
        ),
        (
            "fmi2ExitInitializationMode",
            Toy1::exit,
            vec![InitializationMode],
        ),
        ("fmi2Terminate", Toy1::terminate, vec![StepComplete]),
        ("fmi2Reset", Toy1::reset, STATES.to_vec()),
        ("fmi2DoStep", |t| t.step(0.0, 0.1), vec![StepComplete]),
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
            |t| {
                let mut s = ptr::null_mut();
                let r = t.get_state(&mut s);
                if r == fmi2OK {
                    assert_eq!(t.free_state(&mut s), fmi2OK);
                }
                r
            },
            STATES.to_vec(),
        ),
        (
            "fmi2GetRealStatus",
            |t| {
                let mut v = 0.0;
                // SAFETY: a live instance; one writable value.
                unsafe { api::get_real_status::<Toy>(t.0, fmi2LastSuccessfulTime, &mut v) }
            },
            vec![StepComplete, Terminated],
        ),
        (
            "fmi2CancelStep",
            |t| t.call(api::cancel_step::<Toy>),
            vec![],
        ),
        (
            "fmi2GetDirectionalDerivative",
            |t| t.call(api::get_directional_derivative::<Toy>),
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
    for (call, then) in [
        (Toy1::enter as Call, InitializationMode),
        (Toy1::exit, StepComplete),
        (|t| t.step(0.0, 0.1), StepComplete),
        (Toy1::terminate, Terminated),
        (Toy1::reset, Instantiated),
    ] {
        assert_eq!(call(&t), fmi2OK);
        assert_eq!(t.state(), then);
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
    assert_eq!(t.step(0.0, 0.1), fmi2OK);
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
        // SAFETY: a live instance; no values, NULL arrays.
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
    assert_eq!(t.step(0.0, 0.1), fmi2Error);
    assert_eq!(t.state(), State::Error);
    assert_eq!(t.reset(), fmi2OK);
    assert_eq!(t.enter(), fmi2OK);
    assert_eq!(t.exit(), fmi2OK);
    assert_eq!(t.step(0.0, 0.1), fmi2OK);
    // A warning is a status, not a state change.
    assert_eq!(t.set_real(U, 7.0), fmi2OK);
    assert_eq!(t.step(0.1, 0.1), fmi2Warning);
    assert_eq!(t.state(), State::StepComplete);
    // An error of initialize() is reported as such.
    let t = Toy1::new();
    assert_eq!(t.set_real(GAIN, -1.0), fmi2OK);
    assert_eq!(t.enter(), fmi2OK);
    assert_eq!(t.exit(), fmi2Error);
}

#[test]
fn strings_are_copied_in_and_buffered_per_instance() {
    let (a, b) = (Toy1::new(), Toy1::new());
    let text = CString::new("first % value").unwrap();
    let p = text.as_ptr();
    assert_eq!(
        // SAFETY: a live instance; one value reference and one NUL-terminated string.
        unsafe { api::set_string::<Toy>(a.0, &LABEL, 1, &p) },
        fmi2OK
    );
    drop(text); // the FMU copied it
    assert_eq!(a.enter(), fmi2OK);
    assert_eq!(b.enter(), fmi2OK);
    let (mut pa, mut pb) = (ptr::null(), ptr::null());
    // SAFETY: live instances; one value reference and one writable pointer each.
    unsafe {
        assert_eq!(api::get_string::<Toy>(a.0, &LABEL, 1, &mut pa), fmi2OK);
        assert_eq!(api::get_string::<Toy>(b.0, &LABEL, 1, &mut pb), fmi2OK);
    }
    // SAFETY: the strings the instances returned, valid until their next fmi2GetString.
    let (sa, sb) = unsafe { (CStr::from_ptr(pa), CStr::from_ptr(pb)) };
    assert_eq!(sa.to_str().unwrap(), "first % value");
    assert_eq!(sb.to_str().unwrap(), "a");
    let mut m = 0;
    // SAFETY: a live instance; one value reference and one writable value.
    let s = unsafe { api::get_integer::<Toy>(a.0, &MODE, 1, &mut m) };
    assert_eq!(s, fmi2OK);
    assert_eq!(m, 1);
}

#[test]
fn an_fmu_state_saves_and_restores_everything_but_the_logger() {
    let t = Toy1::in_state(State::StepComplete);
    let mut s = ptr::null_mut();
    assert_eq!(t.set_real(U, 1.0), fmi2OK);
    assert_eq!(t.step(0.0, 0.1), fmi2OK);
    assert_eq!(t.get_state(&mut s), fmi2OK);
    assert_eq!(t.set_real(U, 5.0), fmi2OK);
    assert_eq!(t.step(0.1, 0.1), fmi2OK);
    assert_eq!(t.get_real(Y), (fmi2OK, 10.0));
    assert_eq!(t.terminate(), fmi2OK);
    assert_eq!(t.set_state(s), fmi2OK);
    assert_eq!(t.state(), State::StepComplete);
    assert_eq!(t.get_real(Y), (fmi2OK, 2.0));
    // The time is restored: the next step starts at 0.1.
    assert_eq!(t.step(0.1, 0.1), fmi2OK);
    assert_eq!(t.free_state(&mut s), fmi2OK);
    assert!(s.is_null());
    assert_eq!(t.free_state(&mut s), fmi2OK, "freeing NULL is a no-op");
}

#[test]
fn instantiate_checks_its_arguments() {
    let guid = CString::new(xml::guid::<Toy>()).unwrap();
    let f = NO_CALLBACKS;
    let mk = |name: &CStr, ty, guid: &CStr, res: Option<&CStr>, f: *const _| {
        // SAFETY: NUL-terminated strings (or NULL) and NULL or valid callbacks, during the call.
        unsafe {
            api::instantiate::<Toy>(
                name.as_ptr(),
                ty,
                guid.as_ptr(),
                res.map_or(ptr::null(), |r| r.as_ptr()),
                f,
                0,
                0,
            )
        }
    };
    assert!(mk(c"", fmi2CoSimulation, &guid, None, &f).is_null());
    assert!(mk(c"x", fmi2ModelExchange, &guid, None, &f).is_null());
    assert!(mk(c"x", fmi2CoSimulation, c"{wrong}", None, &f).is_null());
    assert!(mk(c"x", fmi2CoSimulation, &guid, Some(c"ftp://x/y"), &f).is_null());
    assert!(mk(c"x", 1, &guid, None, ptr::null()).is_null());
    let ok = Toy1(mk(
        c"x",
        fmi2CoSimulation,
        &guid,
        Some(c"file:///tmp/some%20dir/resources"),
        &f,
    ));
    assert!(!ok.0.is_null());
    // SAFETY: the live instance just made, not otherwise borrowed.
    let inst = unsafe { Instance::<Toy>::from_ptr(ok.0) }.unwrap();
    assert_eq!(
        inst.resources.as_deref(),
        Some(std::path::Path::new("/tmp/some dir/resources"))
    );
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
