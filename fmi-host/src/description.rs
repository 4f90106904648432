//! What a host reads from modelDescription.xml (FMI 2.0 section 2.2): the GUID, the model
//! identifier of the co-simulation interface, and each ScalarVariable's name, value reference,
//! causality and type, in document order. Read with quick-xml.

use std::collections::HashMap;

use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};

/// The type element of a ScalarVariable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarType {
    Real,
    Integer,
    Boolean,
    String,
    /// set and read with the Integer functions
    Enumeration,
}

/// One ScalarVariable.
#[derive(Clone, Debug)]
pub struct Var {
    pub name: String,
    pub vr: u32,
    pub ty: ScalarType,
    /// the causality attribute ("local" when absent, as the standard defaults it)
    pub causality: String,
}

/// The parts of a model description a host needs.
#[derive(Clone, Debug)]
pub struct Description {
    pub fmi_version: String,
    pub guid: String,
    /// `modelIdentifier` of `<CoSimulation>` (the binary's name), if the FMU has that interface
    pub co_simulation: Option<String>,
    /// the ScalarVariables in document order (index i is the standard's index i + 1)
    pub vars: Vec<Var>,
    by_name: HashMap<String, usize>,
}

fn attr(e: &BytesStart, name: &str) -> Result<Option<String>, String> {
    match e.try_get_attribute(name).map_err(|err| err.to_string())? {
        None => Ok(None),
        Some(a) => a.normalized_value(XmlVersion::Implicit1_0).map(|v| Some(v.into_owned())).map_err(|e| e.to_string()),
    }
}

fn required(e: &BytesStart, name: &str) -> Result<String, String> {
    let tag = e.name().as_ref().to_owned();
    attr(e, name)?.ok_or_else(|| format!("<{tag}> without {name}"))
}

impl Description {
    pub fn parse(xml: &str) -> Result<Description, String> {
        let mut reader = Reader::from_str(xml);
        let mut root = None;
        let mut co_simulation = None;
        let mut vars: Vec<Var> = Vec::new();
        // the ScalarVariable being read, until its type element
        let mut open: Option<(String, u32, String)> = None;
        loop {
            let pos = reader.buffer_position();
            let ev = reader.read_event().map_err(|e| format!("modelDescription.xml at byte {pos}: {e}"))?;
            let (e, empty) = match &ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(e) if e.name().as_ref() == "ScalarVariable" => {
                    if let Some((name, ..)) = open.take() {
                        return Err(format!("ScalarVariable {name} has no type element"));
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            match e.name().as_ref() {
                "fmiModelDescription" => root = Some((required(e, "fmiVersion")?, required(e, "guid")?)),
                "CoSimulation" => co_simulation = Some(required(e, "modelIdentifier")?),
                "ScalarVariable" if !empty => {
                    let name = required(e, "name")?;
                    let vr = required(e, "valueReference")?
                        .parse()
                        .map_err(|err| format!("ScalarVariable {name}: valueReference: {err}"))?;
                    let causality = attr(e, "causality")?.unwrap_or_else(|| "local".into());
                    open = Some((name, vr, causality));
                }
                tag @ ("Real" | "Integer" | "Boolean" | "String" | "Enumeration") => {
                    if let Some((name, vr, causality)) = open.take() {
                        let ty = match tag {
                            "Real" => ScalarType::Real,
                            "Integer" => ScalarType::Integer,
                            "Boolean" => ScalarType::Boolean,
                            "String" => ScalarType::String,
                            _ => ScalarType::Enumeration,
                        };
                        vars.push(Var { name, vr, ty, causality });
                    }
                }
                _ => {}
            }
        }
        let (fmi_version, guid) = root.ok_or("no <fmiModelDescription>")?;
        let mut by_name = HashMap::with_capacity(vars.len());
        for (i, v) in vars.iter().enumerate() {
            if by_name.insert(v.name.clone(), i).is_some() {
                return Err(format!("two ScalarVariables named {}", v.name));
            }
        }
        Ok(Description { fmi_version, guid, co_simulation, vars, by_name })
    }

    /// The variable named `name`.
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.by_name.get(name).map(|&i| &self.vars[i])
    }

    /// Its index in `vars` (document order).
    pub fn index(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// The value reference of `name`, which must have type `ty`.
    pub fn vr_of(&self, name: &str, ty: ScalarType) -> Result<u32, String> {
        match self.var(name) {
            Some(v) if v.ty == ty => Ok(v.vr),
            Some(v) => Err(format!("{name} is {:?}, not {ty:?}", v.ty)),
            None => Err(format!("no variable {name} in modelDescription.xml")),
        }
    }

    /// The value reference of `name`; panics if there is none (a host's test that names a
    /// variable the FMU must have).
    pub fn vr(&self, name: &str) -> u32 {
        self.var(name).unwrap_or_else(|| panic!("no variable {name}")).vr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_variables_in_order() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g&amp;1}">
  <CoSimulation modelIdentifier="M"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="a.b" valueReference="7" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="3" causality="output"><Enumeration declaredType="T"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="1" causality="parameter" variability="fixed">
      <String start="x"/>
    </ScalarVariable>
    <ScalarVariable name="t" valueReference="0" causality="independent"><Real/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let d = Description::parse(xml).unwrap();
        assert_eq!(d.guid, "{g&1}");
        assert_eq!(d.co_simulation.as_deref(), Some("M"));
        let names: Vec<_> = d.vars.iter().map(|v| (v.name.as_str(), v.vr, v.ty)).collect();
        assert_eq!(
            names,
            [
                ("a.b", 7, ScalarType::Real),
                ("e", 3, ScalarType::Enumeration),
                ("s", 1, ScalarType::String),
                ("t", 0, ScalarType::Real)
            ]
        );
        assert_eq!(d.vr_of("a.b", ScalarType::Real), Ok(7));
        assert!(d.vr_of("a.b", ScalarType::Integer).is_err());
        assert_eq!(d.index("s"), Some(2));
        assert_eq!(d.var("e").unwrap().causality, "output");
    }

    #[test]
    fn a_variable_without_type_is_an_error() {
        let xml = r#"<fmiModelDescription fmiVersion="2.0" guid="g"><ModelVariables>
            <ScalarVariable name="x" valueReference="1"></ScalarVariable></ModelVariables></fmiModelDescription>"#;
        assert!(Description::parse(xml).unwrap_err().contains("x has no type"));
    }
}
