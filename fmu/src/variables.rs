//! The variable table of a model: the single source of truth for `modelDescription.xml` (see [`crate::xml`])
//! and for the get/set code of the layer (value reference = position in the table).
//!
//! Each entry carries the model's own key (an enum naming the field it maps to), so the model's get/set code
//! matches on keys and never sees value references; the XML lists the same entries in the same order.

/// `causality` of a variable (the subset the two models use).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
}

impl Causality {
    pub fn xml(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// `variability` of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn xml(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// The base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
}

impl Type {
    pub fn xml(self) -> &'static str {
        match self {
            Type::Real => "Real",
            Type::Integer => "Integer",
            Type::Boolean => "Boolean",
            Type::String => "String",
        }
    }
}

/// A start value.
#[derive(Clone, Debug, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Start {
    pub fn ty(&self) -> Type {
        match self {
            Start::Real(_) => Type::Real,
            Start::Integer(_) => Type::Integer,
            Start::Boolean(_) => Type::Boolean,
            Start::String(_) => Type::String,
        }
    }
}

/// One scalar variable. The `initial` attribute is never written: the defaults of FMI 2.0 (exact for
/// parameters, calculated for calculated parameters and outputs, none for inputs) are what both models
/// mean, and so parameters and inputs carry a start value and the others none.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable<K> {
    pub name: String,
    pub key: K,
    pub ty: Type,
    pub causality: Causality,
    pub variability: Variability,
    pub start: Option<Start>,
    pub unit: Option<&'static str>,
    pub description: String,
}

impl<K> Variable<K> {
    /// Settable before initialisation and in Initialization Mode.
    pub fn is_settable_before_init(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input)
    }

    /// Settable in stepComplete (inputs and tunable parameters).
    pub fn is_settable_in_step(&self) -> bool {
        self.causality == Causality::Input
            || (self.causality == Causality::Parameter && self.variability == Variability::Tunable)
    }

    /// The name without a `[i]` subscript.
    pub fn base_name(&self) -> &str {
        self.name.split('[').next().unwrap_or(&self.name)
    }
}

/// A builder of a table, in the order of the XML. Arrays become `name[1]` ... `name[n]` (the `structured`
/// naming convention).
pub struct Table<K> {
    vars: Vec<Variable<K>>,
}

impl<K: Copy> Default for Table<K> {
    fn default() -> Self {
        Self::new()
    }
}

/// The common attributes of an entry or an array of entries.
#[derive(Clone, Copy, Debug)]
pub struct Attrs {
    pub causality: Causality,
    pub variability: Variability,
    pub unit: Option<&'static str>,
}

impl Attrs {
    pub const fn new(causality: Causality, variability: Variability) -> Attrs {
        Attrs {
            causality,
            variability,
            unit: None,
        }
    }
    pub const fn unit(mut self, unit: &'static str) -> Attrs {
        self.unit = Some(unit);
        self
    }
}

/// A fixed parameter.
pub const PARAMETER: Attrs = Attrs::new(Causality::Parameter, Variability::Fixed);
/// A fixed calculated parameter.
pub const CALCULATED: Attrs = Attrs::new(Causality::CalculatedParameter, Variability::Fixed);
/// A continuous Real input.
pub const INPUT: Attrs = Attrs::new(Causality::Input, Variability::Continuous);
/// A discrete Real input (held over a communication step).
pub const INPUT_DISCRETE: Attrs = Attrs::new(Causality::Input, Variability::Discrete);
/// A continuous Real output.
pub const OUTPUT: Attrs = Attrs::new(Causality::Output, Variability::Continuous);
/// A discrete output (computed at a communication point and held over the step).
pub const OUTPUT_DISCRETE: Attrs = Attrs::new(Causality::Output, Variability::Discrete);

impl<K: Copy> Table<K> {
    pub fn new() -> Self {
        Table { vars: Vec::new() }
    }

    fn push(
        &mut self,
        name: String,
        key: K,
        ty: Type,
        a: Attrs,
        start: Option<Start>,
        desc: String,
    ) {
        self.vars.push(Variable {
            name,
            key,
            ty,
            causality: a.causality,
            variability: a.variability,
            start,
            unit: a.unit,
            description: desc,
        });
    }

    /// A Real; `start` is required for parameters and inputs and must be None otherwise (checked by the XML
    /// generator's tests).
    pub fn real(
        &mut self,
        name: &str,
        key: K,
        a: Attrs,
        start: Option<f64>,
        desc: &str,
    ) -> &mut Self {
        self.push(
            name.into(),
            key,
            Type::Real,
            a,
            start.map(Start::Real),
            desc.into(),
        );
        self
    }

    /// Reals `name[1]` .. `name[n]`, keys `key(0)` .. `key(n - 1)`, starts `start[i]` when given.
    pub fn reals(
        &mut self,
        name: &str,
        n: usize,
        key: impl Fn(usize) -> K,
        a: Attrs,
        start: Option<&[f64]>,
        desc: &str,
    ) -> &mut Self {
        for i in 0..n {
            self.push(
                format!("{name}[{}]", i + 1),
                key(i),
                Type::Real,
                a,
                start.map(|s| Start::Real(s[i])),
                format!("{desc} ({})", i + 1),
            );
        }
        self
    }

    pub fn integer(
        &mut self,
        name: &str,
        key: K,
        a: Attrs,
        start: Option<i32>,
        desc: &str,
    ) -> &mut Self {
        self.push(
            name.into(),
            key,
            Type::Integer,
            a,
            start.map(Start::Integer),
            desc.into(),
        );
        self
    }

    pub fn boolean(
        &mut self,
        name: &str,
        key: K,
        a: Attrs,
        start: Option<bool>,
        desc: &str,
    ) -> &mut Self {
        self.push(
            name.into(),
            key,
            Type::Boolean,
            a,
            start.map(Start::Boolean),
            desc.into(),
        );
        self
    }

    pub fn string(
        &mut self,
        name: &str,
        key: K,
        a: Attrs,
        start: Option<&str>,
        desc: &str,
    ) -> &mut Self {
        self.push(
            name.into(),
            key,
            Type::String,
            a,
            start.map(|s| Start::String(s.into())),
            desc.into(),
        );
        self
    }

    pub fn build(&mut self) -> Vec<Variable<K>> {
        std::mem::take(&mut self.vars)
    }
}
