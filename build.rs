//! Generates the FMU's interface from the two source tables, so nothing is kept in step by hand:
//! - `modelDescription/variables.toml`: name, type, causality, variability, unit, description,
//!   and the Rust place of every variable; copies per wheel, axle, motor or mode are written once
//!   with `positions` and `{placeholder}`s and expanded here (`expand`; syntax at the top of
//!   that file);
//! - `params/default.toml`: the start value of every parameter.
//!
//! Writes into OUT_DIR: `modelDescription.xml`, `vars_generated.rs` (value-reference table,
//! metadata and the get/set dispatch over `model::Vars`), `index.html` (the FMU's documentation
//! page) and `VARIABLES.md` (the README's variable reference). The GUID is a hash of the generated
//! description, so any interface change changes it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;
use serde::Deserialize;
use sha2::{Digest, Sha256};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    /// Named position lists, for `positions = "<list>"`.
    #[serde(default)]
    positions: BTreeMap<String, Vec<toml::Table>>,
    unit: Vec<Unit>,
    /// The entries as written; `expand` turns them into `Var`s.
    variable: Vec<toml::Table>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Unit {
    name: String,
    #[serde(default)]
    kg: i32,
    #[serde(default)]
    m: i32,
    #[serde(default)]
    s: i32,
    #[serde(default)]
    #[serde(rename = "A")]
    ampere: i32,
    #[serde(default)]
    rad: i32,
    factor: Option<f64>,
    #[serde(default)]
    display: Vec<DisplayUnit>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DisplayUnit {
    name: String,
    factor: f64,
}

#[derive(Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct Var {
    name: String,
    #[serde(rename = "type")]
    ty: String,
    causality: String,
    variability: String,
    unit: Option<String>,
    display_unit: Option<String>,
    start: Option<toml::Value>,
    min: Option<toml::Value>,
    max: Option<toml::Value>,
    /// "min", "max" or "both": that bound itself is out of range (x > min, x < max). Not in the
    /// XML (FMI bounds are inclusive); the interface layer checks it and the docs show it.
    exclusive: Option<String>,
    /// Name prefix of constants `<P>_MIN` / `<P>_MAX` generated into `bounds_generated.rs` for
    /// model code that depends on the bounds (array sizes): one source for both.
    constant: Option<String>,
    depends: Option<Vec<String>>,
    start_from: Option<String>,
    rust: String,
    description: String,
}

/// A variable with everything resolved: value reference, start value as text.
struct Resolved {
    v: Var,
    vr: u32,
    start: Option<String>,
}

const TYPES: [&str; 4] = ["Real", "Integer", "Boolean", "String"];
const VARS: &str = "modelDescription/variables.toml";

fn main() {
    let vars_path = VARS;
    let params_path = "params/default.toml";
    println!("cargo:rerun-if-changed={vars_path}");
    println!("cargo:rerun-if-changed={params_path}");
    println!("cargo:rerun-if-changed=build.rs");

    let table: Table = toml::from_str(&read(vars_path)).unwrap_or_else(|e| fail(vars_path, e));
    let defaults: toml::Table = toml::from_str(&read(params_path)).unwrap_or_else(|e| fail(params_path, e));
    let mut flat = BTreeMap::new();
    flatten("", &defaults, &mut flat);

    let lists = position_lists(&table.positions);
    let vars = expand(&table.variable, &lists);
    let resolved = resolve(&vars, &flat);
    let units: BTreeMap<&str, &Unit> = table.unit.iter().map(|u| (u.name.as_str(), u)).collect();
    for r in &resolved {
        if let Some(u) = &r.v.unit {
            let unit = units.get(u.as_str()).unwrap_or_else(|| panic!("{}: unit {u} is not declared", r.v.name));
            if let Some(du) = &r.v.display_unit {
                assert!(
                    unit.display.iter().any(|d| &d.name == du),
                    "{}: display unit {du} not declared for {u}",
                    r.v.name
                );
            }
        }
    }

    let placeholder = "00000000-0000-0000-0000-000000000000";
    let xml_template = model_description(&table, &resolved, placeholder);
    let hash = Sha256::digest(xml_template.as_bytes());
    let h: String = hash.iter().take(16).map(|b| format!("{b:02x}")).collect();
    let guid = format!("{}-{}-{}-{}-{}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32]);
    let xml = xml_template.replace(placeholder, &guid);

    let out = std::env::var("OUT_DIR").expect("OUT_DIR");
    let out = Path::new(&out);
    std::fs::write(out.join("modelDescription.xml"), &xml).expect("write xml");
    std::fs::write(out.join("vars_generated.rs"), rust_code(&resolved, &guid)).expect("write rs");
    std::fs::write(out.join("bounds_generated.rs"), bounds_code(&resolved)).expect("write bounds");
    std::fs::write(out.join("index.html"), html(&resolved, &guid)).expect("write html");
    std::fs::write(out.join("VARIABLES.md"), markdown(&resolved)).expect("write md");
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| fail(path, e))
}

fn fail(path: &str, e: impl std::fmt::Display) -> ! {
    panic!("{path}: {e}")
}

fn flatten(prefix: &str, t: &toml::Table, out: &mut BTreeMap<String, toml::Value>) {
    for (k, v) in t {
        let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(sub) => flatten(&name, sub, out),
            other => {
                out.insert(name, other.clone());
            }
        }
    }
}

// ---------------------------------------------------------------- expansion of `positions`

/// Placeholders every position has: its name, its 0-based index in the list, the name in lower case.
const AUTOMATIC: [&str; 3] = ["pos", "i", "lower"];

/// One position of a list: placeholder name -> value (`pos`, `i`, `lower` and the list's own).
type Position = BTreeMap<String, String>;

/// The `[positions]` lists, checked, with the automatic placeholders added.
fn position_lists(raw: &BTreeMap<String, Vec<toml::Table>>) -> BTreeMap<String, Vec<Position>> {
    let mut lists = BTreeMap::new();
    for (list, entries) in raw {
        let ctx = format!("{VARS}: [positions] {list}");
        assert!(!entries.is_empty(), "{ctx}: the list is empty");
        let mut out: Vec<Position> = Vec::new();
        for (i, e) in entries.iter().enumerate() {
            let mut p = Position::new();
            for (k, v) in e {
                assert!(is_ident(k), "{ctx}: position {}: {k:?} is not a placeholder name (letters, digits, _)", i + 1);
                assert!(
                    k == "pos" || !AUTOMATIC.contains(&k.as_str()),
                    "{ctx}: position {}: {{{k}}} is automatic",
                    i + 1
                );
                let text = v.as_str().unwrap_or_else(|| panic!("{ctx}: position {}: {k} = {v} is not a string", i + 1));
                p.insert(k.clone(), text.to_owned());
            }
            let pos = p.get("pos").cloned().unwrap_or_else(|| panic!("{ctx}: position {} has no `pos`", i + 1));
            assert!(out.iter().all(|q| q["pos"] != pos), "{ctx}: position {pos} is listed twice");
            if let Some(first) = out.first() {
                let keys =
                    |p: &Position| p.keys().filter(|k| !AUTOMATIC.contains(&k.as_str())).cloned().collect::<Vec<_>>();
                assert_eq!(
                    keys(first),
                    keys(&p),
                    "{ctx}: position {pos} does not define the same placeholders as {}",
                    first["pos"]
                );
            }
            out.push(with_automatic(p, i));
        }
        lists.insert(list.clone(), out);
    }
    lists
}

fn with_automatic(mut p: Position, i: usize) -> Position {
    let lower = p["pos"].to_lowercase();
    p.insert("i".into(), i.to_string());
    p.insert("lower".into(), lower);
    p
}

fn is_ident(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The placeholders `{name}` in `s`, in order, with their byte ranges (other braces are text).
fn placeholder_spans(s: &str) -> Vec<(std::ops::Range<usize>, &str)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(a) = s[from..].find('{').map(|a| from + a) {
        from = a + 1;
        if let Some(b) = s[from..].find('}').map(|b| from + b) {
            if is_ident(&s[from..b]) {
                out.push((a..b + 1, &s[from..b]));
                from = b + 1;
            }
        }
    }
    out
}

fn placeholders(s: &str) -> Vec<&str> {
    placeholder_spans(s).into_iter().map(|(_, p)| p).collect()
}

/// The first placeholder in any string of `v`, as (field, placeholder).
fn first_placeholder(t: &toml::Table) -> Option<(String, String)> {
    fn walk(v: &toml::Value) -> Option<String> {
        match v {
            toml::Value::String(s) => placeholders(s).first().map(|p| p.to_string()),
            toml::Value::Array(a) => a.iter().find_map(walk),
            toml::Value::Table(t) => t.values().find_map(walk),
            _ => None,
        }
    }
    t.iter().find_map(|(k, v)| walk(v).map(|p| (k.clone(), p)))
}

/// Replaces the placeholders in every string of `t` (recursively) by the position's values.
fn substitute(t: &mut toml::Table, p: &Position, ctx: &str) {
    fn walk(v: &mut toml::Value, p: &Position, ctx: &str, field: &str) {
        match v {
            toml::Value::String(s) => {
                let mut text = String::new();
                let mut last = 0;
                for (range, ph) in placeholder_spans(s) {
                    let value = p.get(ph).unwrap_or_else(|| {
                        let known: Vec<String> = p.keys().map(|k| format!("{{{k}}}")).collect();
                        panic!("{ctx}: {field}: unknown placeholder {{{ph}}} (this list has {})", known.join(", "))
                    });
                    text.push_str(&s[last..range.start]);
                    text.push_str(value);
                    last = range.end;
                }
                text.push_str(&s[last..]);
                *s = text;
            }
            toml::Value::Array(a) => a.iter_mut().for_each(|x| walk(x, p, ctx, field)),
            toml::Value::Table(t) => t.iter_mut().for_each(|(k, x)| walk(x, p, ctx, &format!("{field}.{k}"))),
            _ => {}
        }
    }
    for (k, v) in t.iter_mut() {
        walk(v, p, ctx, k);
    }
}

/// How error messages name the entry `n` (0-based): its number and name as written (the first
/// member's for a group).
fn entry_label(n: usize, entry: &toml::Table) -> String {
    let name = match (entry.get("name"), entry.get("group")) {
        (Some(toml::Value::String(s)), _) => format!("{s:?}"),
        (_, Some(toml::Value::Array(members))) => match members.first().and_then(|m| m.get("name")) {
            Some(toml::Value::String(s)) => format!("group {s:?}, ... ({} members)", members.len()),
            _ => "group".into(),
        },
        _ => "(no name)".into(),
    };
    format!("{VARS}: [[variable]] #{} {name}", n + 1)
}

/// The variables of the table in order: an entry with `positions` becomes one variable per
/// position (per position and member with `[[variable.group]]`); the others are taken as they are.
fn expand(entries: &[toml::Table], lists: &BTreeMap<String, Vec<Position>>) -> Vec<Var> {
    let mut out = Vec::new();
    let mut declared_by: BTreeMap<String, String> = BTreeMap::new();
    let mut push = |label: &str, t: toml::Table| {
        let name = t.get("name").and_then(|x| x.as_str()).unwrap_or_else(|| panic!("{label}: no name")).to_owned();
        let v: Var = toml::Value::Table(t).try_into().unwrap_or_else(|e| panic!("{label}: {name}: {e}"));
        if let Some(other) = declared_by.insert(name.clone(), label.to_owned()) {
            if other == label {
                panic!("{label}: expands to {name} more than once (a placeholder in the name that varies with the position is missing)");
            }
            panic!(
                "{label}: {name} is already declared by {}",
                other.trim_start_matches(VARS).trim_start_matches(": ")
            );
        }
        out.push(v);
    };
    for (n, entry) in entries.iter().enumerate() {
        let label = entry_label(n, entry);
        let mut base = entry.clone();
        let positions = base.remove("positions");
        let group = base.remove("group");
        let Some(positions) = positions else {
            assert!(group.is_none(), "{label}: [[variable.group]] without `positions`");
            assert!(!base.contains_key("override"), "{label}: `override` without `positions`");
            if let Some((field, ph)) = first_placeholder(&base) {
                panic!("{label}: placeholder {{{ph}}} in {field}, but the entry has no `positions`");
            }
            push(&label, base);
            continue;
        };
        let (list_name, list) = match &positions {
            toml::Value::String(s) => {
                let list = lists.get(s).unwrap_or_else(|| {
                    let known: Vec<&str> = lists.keys().map(|k| k.as_str()).collect();
                    panic!("{label}: unknown position list {s:?} (known: {})", known.join(", "))
                });
                (format!("{s:?}"), list.clone())
            }
            toml::Value::Array(a) if !a.is_empty() => {
                let mut list: Vec<Position> = Vec::new();
                for (i, x) in a.iter().enumerate() {
                    let pos = x.as_str().unwrap_or_else(|| panic!("{label}: positions: {x} is not a position name"));
                    assert!(list.iter().all(|q| q["pos"] != pos), "{label}: positions: {pos} is listed twice");
                    list.push(with_automatic(Position::from([("pos".to_owned(), pos.to_owned())]), i));
                }
                (positions.to_string(), list)
            }
            other => panic!("{label}: positions = {other}: neither a list name nor an array of position names"),
        };
        let members: Vec<toml::Table> = match group {
            None => vec![toml::Table::new()],
            Some(toml::Value::Array(a)) if !a.is_empty() => {
                assert!(!base.contains_key("override"), "{label}: `override` belongs in the group's members");
                assert!(!base.contains_key("name"), "{label}: a group's names belong in its members");
                a.into_iter()
                    .map(|m| match m {
                        toml::Value::Table(t) => t,
                        other => panic!("{label}: group member {other} is not a table"),
                    })
                    .collect()
            }
            Some(other) => panic!("{label}: group = {other}: not a non-empty array of [[variable.group]] tables"),
        };
        // Each member with the entry's fields, and its per-position overrides.
        let mut templates = Vec::new();
        for m in members {
            for k in ["positions", "group"] {
                assert!(!m.contains_key(k), "{label}: a group member cannot have `{k}`");
            }
            let mut t = base.clone();
            t.extend(m);
            let name = t.get("name").and_then(|x| x.as_str()).unwrap_or_else(|| panic!("{label}: no name")).to_owned();
            assert!(
                !placeholders(&name).is_empty(),
                "{label}: has positions = {list_name} but the name {name:?} has no placeholder such as {{pos}}"
            );
            // what the override errors name: the entry, and in a group the member
            let who = if entry.contains_key("group") { format!("{label}: member {name:?}") } else { label.clone() };
            let overrides = match t.remove("override") {
                None => toml::Table::new(),
                Some(toml::Value::Table(o)) => o,
                Some(other) => panic!("{who}: override = {other} is not a table"),
            };
            for (pos, o) in &overrides {
                assert!(
                    list.iter().any(|q| &q["pos"] == pos),
                    "{who}: override.{pos}: {pos} is not a position of {list_name}"
                );
                let o = o.as_table().unwrap_or_else(|| panic!("{who}: override.{pos} is not a table"));
                for k in ["name", "positions", "group", "override"] {
                    assert!(!o.contains_key(k), "{who}: override.{pos} cannot set `{k}`");
                }
            }
            templates.push((t, overrides));
        }
        for p in &list {
            for (t, overrides) in &templates {
                let mut v = t.clone();
                if let Some(o) = overrides.get(&p["pos"]).and_then(|o| o.as_table()) {
                    v.extend(o.clone());
                }
                substitute(&mut v, p, &format!("{label} at {}", p["pos"]));
                push(&label, v);
            }
        }
    }
    out
}

fn resolve(vars: &[Var], flat: &BTreeMap<String, toml::Value>) -> Vec<Resolved> {
    let mut next_vr = [0u32; 4];
    let mut out = Vec::new();
    for v in vars {
        let ti = TYPES.iter().position(|t| *t == v.ty).unwrap_or_else(|| panic!("{}: bad type {}", v.name, v.ty));
        assert!(["input", "output", "parameter"].contains(&v.causality.as_str()), "{}: bad causality", v.name);
        assert!(
            ["continuous", "discrete", "fixed", "tunable"].contains(&v.variability.as_str()),
            "{}: bad variability",
            v.name
        );
        if v.ty != "Real" {
            assert!(v.variability != "continuous", "{}: only Real can be continuous", v.name);
        }
        let start = match v.causality.as_str() {
            // ParamsFile names the defaults file itself, so its start is in the table
            "parameter" if v.ty == "String" && v.start.is_some() => v.start.clone(),
            "parameter" => {
                assert!(v.start.is_none(), "{}: a parameter's start value belongs in params/default.toml", v.name);
                Some(
                    flat.get(&v.name)
                        .cloned()
                        .unwrap_or_else(|| panic!("{} has no value in params/default.toml", v.name)),
                )
            }
            "input" => match &v.start_from {
                Some(p) => {
                    Some(flat.get(p).cloned().unwrap_or_else(|| panic!("{}: start_from {p} has no default", v.name)))
                }
                None => Some(v.start.clone().unwrap_or_else(|| zero(&v.ty))),
            },
            _ => {
                assert!(v.start.is_none(), "{}: outputs take no start value", v.name);
                assert!(v.depends.is_some(), "{}: outputs must list their direct dependencies", v.name);
                None
            }
        };
        let start = start.map(|s| value_text(&v.name, &v.ty, &s));
        out.push(Resolved { v: v.clone(), vr: next_vr[ti], start });
        next_vr[ti] += 1;
    }
    for k in flat.keys() {
        assert!(
            vars.iter().any(|v| &v.name == k && v.causality == "parameter"),
            "params/default.toml: {k} is not a parameter in modelDescription/variables.toml"
        );
    }
    out
}

fn zero(ty: &str) -> toml::Value {
    match ty {
        "Real" => toml::Value::Float(0.0),
        "Integer" => toml::Value::Integer(0),
        "Boolean" => toml::Value::Boolean(false),
        _ => toml::Value::String(String::new()),
    }
}

/// The value as FMI XML text; also checks the TOML type against the variable's type.
fn value_text(name: &str, ty: &str, v: &toml::Value) -> String {
    match (ty, v) {
        ("Real", toml::Value::Float(f)) => real_text(*f),
        ("Real", toml::Value::Integer(i)) => real_text(*i as f64),
        ("Integer", toml::Value::Integer(i)) => i.to_string(),
        ("Boolean", toml::Value::Boolean(b)) => b.to_string(),
        ("String", toml::Value::String(s)) => s.clone(),
        _ => panic!("{name}: value {v} does not fit type {ty}"),
    }
}

/// Shortest text that parses back to the same f64 (Rust's `{:?}` guarantees the round trip).
fn real_text(f: f64) -> String {
    format!("{f:?}")
}

fn model_description(table: &Table, vars: &[Resolved], guid: &str) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None))).unwrap();
    let mut root = BytesStart::new("fmiModelDescription");
    root.push_attribute(("fmiVersion", "2.0"));
    root.push_attribute(("modelName", "EvPropulsion"));
    root.push_attribute(("guid", format!("{{{guid}}}").as_str()));
    root.push_attribute((
        "description",
        "Modular electric-vehicle propulsion: main control unit, torque management and powertrain (0, 1 or 2 motors per axle)",
    ));
    root.push_attribute(("version", env!("CARGO_PKG_VERSION")));
    root.push_attribute(("generationTool", "EvPropulsion build.rs"));
    root.push_attribute(("variableNamingConvention", "structured"));
    root.push_attribute(("numberOfEventIndicators", "0"));
    w.write_event(Event::Start(root)).unwrap();

    let mut cs = BytesStart::new("CoSimulation");
    for (k, v) in [
        ("modelIdentifier", "EvPropulsion"),
        ("needsExecutionTool", "false"),
        ("canHandleVariableCommunicationStepSize", "true"),
        ("canInterpolateInputs", "false"),
        ("maxOutputDerivativeOrder", "0"),
        ("canRunAsynchronuously", "false"),
        ("canBeInstantiatedOnlyOncePerProcess", "false"),
        ("canNotUseMemoryManagementFunctions", "true"),
        ("canGetAndSetFMUstate", "true"),
        ("canSerializeFMUstate", "true"),
        ("providesDirectionalDerivative", "false"),
    ] {
        cs.push_attribute((k, v));
    }
    w.write_event(Event::Empty(cs)).unwrap();

    w.write_event(Event::Start(BytesStart::new("UnitDefinitions"))).unwrap();
    for u in &table.unit {
        let mut e = BytesStart::new("Unit");
        e.push_attribute(("name", u.name.as_str()));
        w.write_event(Event::Start(e)).unwrap();
        let mut b = BytesStart::new("BaseUnit");
        for (k, x) in [("kg", u.kg), ("m", u.m), ("s", u.s), ("A", u.ampere), ("rad", u.rad)] {
            if x != 0 {
                b.push_attribute((k, x.to_string().as_str()));
            }
        }
        if let Some(f) = u.factor {
            b.push_attribute(("factor", real_text(f).as_str()));
        }
        w.write_event(Event::Empty(b)).unwrap();
        for d in &u.display {
            let mut e = BytesStart::new("DisplayUnit");
            e.push_attribute(("name", d.name.as_str()));
            e.push_attribute(("factor", real_text(d.factor).as_str()));
            w.write_event(Event::Empty(e)).unwrap();
        }
        w.write_event(Event::End(BytesEnd::new("Unit"))).unwrap();
    }
    w.write_event(Event::End(BytesEnd::new("UnitDefinitions"))).unwrap();

    w.write_event(Event::Start(BytesStart::new("LogCategories"))).unwrap();
    for (name, desc) in LOG_CATEGORIES {
        let mut e = BytesStart::new("Category");
        e.push_attribute(("name", name));
        e.push_attribute(("description", desc));
        w.write_event(Event::Empty(e)).unwrap();
    }
    w.write_event(Event::End(BytesEnd::new("LogCategories"))).unwrap();

    let mut de = BytesStart::new("DefaultExperiment");
    de.push_attribute(("startTime", "0.0"));
    de.push_attribute(("stopTime", "10.0"));
    de.push_attribute(("stepSize", "0.001"));
    w.write_event(Event::Empty(de)).unwrap();

    w.write_event(Event::Start(BytesStart::new("ModelVariables"))).unwrap();
    for (i, r) in vars.iter().enumerate() {
        w.write_event(Event::Comment(quick_xml::events::BytesText::new(&format!(" index {} ", i + 1)))).unwrap();
        let mut e = BytesStart::new("ScalarVariable");
        e.push_attribute(("name", r.v.name.as_str()));
        e.push_attribute(("valueReference", r.vr.to_string().as_str()));
        e.push_attribute(("description", r.v.description.as_str()));
        e.push_attribute(("causality", r.v.causality.as_str()));
        e.push_attribute(("variability", r.v.variability.as_str()));
        w.write_event(Event::Start(e)).unwrap();
        let mut t = BytesStart::new(r.v.ty.as_str());
        if let Some(u) = &r.v.unit {
            t.push_attribute(("unit", u.as_str()));
        }
        if let Some(du) = &r.v.display_unit {
            t.push_attribute(("displayUnit", du.as_str()));
        }
        if let Some(m) = &r.v.min {
            t.push_attribute(("min", value_text(&r.v.name, &r.v.ty, m).as_str()));
        }
        if let Some(m) = &r.v.max {
            t.push_attribute(("max", value_text(&r.v.name, &r.v.ty, m).as_str()));
        }
        if let Some(s) = &r.start {
            t.push_attribute(("start", s.as_str()));
        }
        w.write_event(Event::Empty(t)).unwrap();
        w.write_event(Event::End(BytesEnd::new("ScalarVariable"))).unwrap();
    }
    w.write_event(Event::End(BytesEnd::new("ModelVariables"))).unwrap();

    let index_of = |name: &str| -> usize {
        1 + vars
            .iter()
            .position(|r| r.v.name == name)
            .unwrap_or_else(|| panic!("depends names unknown variable {name}"))
    };
    w.write_event(Event::Start(BytesStart::new("ModelStructure"))).unwrap();
    w.write_event(Event::Start(BytesStart::new("Outputs"))).unwrap();
    let outputs: Vec<(usize, &Resolved)> =
        vars.iter().enumerate().filter(|(_, r)| r.v.causality == "output").map(|(i, r)| (i + 1, r)).collect();
    for (i, r) in &outputs {
        let mut deps: Vec<usize> = r.v.depends.as_ref().unwrap().iter().map(|d| index_of(d)).collect();
        for (d, name) in deps.iter().zip(r.v.depends.as_ref().unwrap()) {
            assert_eq!(
                vars[d - 1].v.causality,
                "input",
                "{}: may depend directly on inputs only, not {name}",
                r.v.name
            );
        }
        deps.sort_unstable();
        let mut e = BytesStart::new("Unknown");
        e.push_attribute(("index", i.to_string().as_str()));
        let text: Vec<String> = deps.iter().map(|d| d.to_string()).collect();
        e.push_attribute(("dependencies", text.join(" ").as_str()));
        w.write_event(Event::Empty(e)).unwrap();
    }
    w.write_event(Event::End(BytesEnd::new("Outputs"))).unwrap();
    // Initial values of the outputs depend on parameters and inputs alike: no dependency list
    // (FMI 2.0: absent = depends on all knowns).
    w.write_event(Event::Start(BytesStart::new("InitialUnknowns"))).unwrap();
    for (i, _) in &outputs {
        let mut e = BytesStart::new("Unknown");
        e.push_attribute(("index", i.to_string().as_str()));
        w.write_event(Event::Empty(e)).unwrap();
    }
    w.write_event(Event::End(BytesEnd::new("InitialUnknowns"))).unwrap();
    w.write_event(Event::End(BytesEnd::new("ModelStructure"))).unwrap();
    w.write_event(Event::End(BytesEnd::new("fmiModelDescription"))).unwrap();
    let mut s = String::from_utf8(w.into_inner()).unwrap();
    s.push('\n');
    s
}

/// FMI log categories (name, description); the Rust side gets the same list.
const LOG_CATEGORIES: [(&str, &str); 5] = [
    ("logStatusWarning", "Warnings: clamped or ignored values, recoverable misuse"),
    ("logStatusError", "Errors: rejected calls, invalid values or parameters, illegal call sequences"),
    ("logStatusFatal", "Fatal errors: internal faults caught at the FMI boundary"),
    ("logCalls", "Every FMI call with its arguments (debug; verbose)"),
    ("logParams", "Parameter files loaded and the values they set"),
];

fn rust_ty(ty: &str) -> &'static str {
    match ty {
        "Real" => "f64",
        "Integer" => "i32",
        "Boolean" => "bool",
        _ => "&str",
    }
}

/// (min exclusive, max exclusive) of `v`, checked.
fn exclusive(v: &Var) -> (bool, bool) {
    if v.exclusive.is_some() && v.causality == "input" {
        // an input out of range is clamped to the bound, which an exclusive bound excludes
        panic!("{VARS}: {}: exclusive bounds are for parameters only", v.name);
    }
    match v.exclusive.as_deref() {
        None => (false, false),
        Some("min") if v.min.is_some() => (true, false),
        Some("max") if v.max.is_some() => (false, true),
        Some("both") if v.min.is_some() && v.max.is_some() => (true, true),
        Some(e) => {
            panic!("{VARS}: {}: exclusive = {e:?} must be \"min\", \"max\" or \"both\", of a bound it has", v.name)
        }
    }
}

/// The bound constants of the variables that name a `constant` prefix.
fn bounds_code(vars: &[Resolved]) -> String {
    let mut s = String::from("// Generated by build.rs from modelDescription/variables.toml (`constant`).\n");
    for r in vars {
        let Some(c) = &r.v.constant else { continue };
        let ty = match r.v.ty.as_str() {
            "Integer" => "i32",
            "Real" => "f64",
            t => panic!("{VARS}: {}: constant = {c:?} on a {t} variable", r.v.name),
        };
        for (suffix, b) in [("MIN", &r.v.min), ("MAX", &r.v.max)] {
            let Some(b) = b else { panic!("{VARS}: {}: constant = {c:?} but no {suffix} bound", r.v.name) };
            let text = match (ty, b) {
                ("i32", toml::Value::Integer(i)) => i.to_string(),
                ("f64", toml::Value::Float(f)) => format!("{f:?}"),
                ("f64", toml::Value::Integer(i)) => format!("{:?}", *i as f64),
                _ => panic!("{VARS}: {}: {suffix} bound {b} does not fit {ty}", r.v.name),
            };
            let _ = writeln!(s, "/// `{}` {} bound, from the variable table.", r.v.name, suffix.to_lowercase());
            let _ = writeln!(s, "pub const {c}_{suffix}: {ty} = {text};");
        }
    }
    s
}

fn rust_code(vars: &[Resolved], guid: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "// Generated by build.rs from modelDescription/variables.toml and params/default.toml.");
    let _ = writeln!(s, "/// GUID of the generated modelDescription.xml (hash of its content).");
    let _ = writeln!(s, "pub const GUID: &str = \"{{{guid}}}\";");
    let _ = writeln!(s, "/// FMI log categories declared in modelDescription.xml, in that order.");
    let _ = writeln!(s, "pub const LOG_CATEGORIES: [&str; {}] = [", LOG_CATEGORIES.len());
    for (n, _) in LOG_CATEGORIES {
        let _ = writeln!(s, "    {n:?},");
    }
    let _ = writeln!(s, "];");
    let _ = writeln!(s, "/// The same names as C strings, for the logger callback.");
    let _ = writeln!(s, "pub const LOG_CATEGORIES_C: [&core::ffi::CStr; {}] = [", LOG_CATEGORIES.len());
    for (n, _) in LOG_CATEGORIES {
        let _ = writeln!(s, "    c{n:?},");
    }
    let _ = writeln!(s, "];");
    let _ = writeln!(s, "/// A log category: its index in [`LOG_CATEGORIES`] (the name without `log`).");
    let _ = writeln!(s, "#[derive(Clone, Copy, Debug, PartialEq, Eq)]");
    let _ = writeln!(s, "pub enum LogCategory {{");
    for (i, (n, _)) in LOG_CATEGORIES.iter().enumerate() {
        let variant = n.strip_prefix("log").expect("log categories are named log...");
        let _ = writeln!(s, "    {variant} = {i},");
    }
    let _ = writeln!(s, "}}");
    let _ = writeln!(s, "/// Number of variables.");
    let _ = writeln!(s, "pub const N_VARS: usize = {};", vars.len());
    let _ = writeln!(s, "/// Every variable, in modelDescription order.");
    let _ = writeln!(s, "pub static VARIABLES: [VarInfo; N_VARS] = [");
    for r in vars {
        let bound = |b: &Option<toml::Value>| -> String {
            match b {
                Some(toml::Value::Float(f)) => format!("Some({f:?})"),
                Some(toml::Value::Integer(i)) => format!("Some({:?})", *i as f64),
                _ => "None".into(),
            }
        };
        let _ = writeln!(
            s,
            "    VarInfo {{ name: {:?}, vr: {}, ty: VarType::{}, causality: Causality::{}, variability: Variability::{}, unit: {:?}, min: {}, max: {}, min_exclusive: {}, max_exclusive: {} }},",
            r.v.name,
            r.vr,
            r.v.ty,
            cap(&r.v.causality),
            cap(&r.v.variability),
            r.v.unit.clone().unwrap_or_default(),
            bound(&r.v.min),
            bound(&r.v.max),
            exclusive(&r.v).0,
            exclusive(&r.v).1,
        );
    }
    let _ = writeln!(s, "];");

    // index lookup per type: value references are dense per type, so a table
    for ty in TYPES {
        let lower = ty.to_lowercase();
        let upper = ty.to_uppercase();
        let idx: Vec<String> =
            vars.iter().enumerate().filter(|(_, r)| r.v.ty == ty).map(|(i, _)| i.to_string()).collect();
        let _ = writeln!(s, "/// VARIABLES index of each {ty} value reference (dense: vr 0, 1, ...).");
        let _ = writeln!(s, "pub const {upper}_INDEX: [usize; {}] = [{}];", idx.len(), idx.join(", "));
        let _ = writeln!(s, "/// Index into VARIABLES of the {ty} variable with value reference `vr`.");
        let _ = writeln!(s, "#[inline]");
        let _ = writeln!(s, "pub fn index_{lower}(vr: u32) -> Option<usize> {{");
        let _ = writeln!(s, "    {upper}_INDEX.get(vr as usize).copied()\n}}");
    }
    // the real-time path of fmi2SetReal / fmi2GetReal: per Real value reference, the input's
    // range (finite bounds, so a non-finite value fails the test) or an empty range for anything
    // else, which sends the call to the checked path; where the variable lives in Vars (every
    // Real is an f64 field or an element of an f64 array, checked below;
    // `real_slots_match_the_dispatch` checks the table against get_real/set_real); its VARIABLES
    // index
    let slots: Vec<String> = vars
        .iter()
        .enumerate()
        .filter(|(_, r)| r.v.ty == "Real")
        .map(|(i, r)| {
            let f = |b: &Option<toml::Value>, d: f64| match b {
                Some(toml::Value::Float(f)) => *f,
                Some(toml::Value::Integer(i)) => *i as f64,
                _ => d,
            };
            let (lo, hi) =
                if r.v.causality == "input" { (f(&r.v.min, f64::MIN), f(&r.v.max, f64::MAX)) } else { (1.0, 0.0) };
            let field = match r.v.rust.strip_suffix(']').and_then(|p| p.rsplit_once('[')) {
                Some((array, "0")) => format!("core::mem::offset_of!(Vars, {array})"),
                Some((array, k)) => format!("core::mem::offset_of!(Vars, {array}) + {k} * F64"),
                None => format!("core::mem::offset_of!(Vars, {})", r.v.rust),
            };
            let array = r.v.rust.split('[').next().unwrap_or_default();
            let deferred = DEFERRED_OUTPUTS.contains(&array);
            format!("RealSlot {{ lo: {lo:?}, hi: {hi:?}, field: {field}, index: {i}, deferred: {deferred} }}")
        })
        .collect();
    let _ = writeln!(s, "const F64: usize = core::mem::size_of::<f64>();");
    let _ = writeln!(s, "/// Per Real value reference: the real-time path's [`RealSlot`].");
    let _ = writeln!(s, "pub const REAL_SLOT: [RealSlot; {}] = [", slots.len());
    for slot in &slots {
        let _ = writeln!(s, "    {slot},");
    }
    let _ = writeln!(s, "];");
    // what the FMI layer's pointer access relies on, checked by the compiler: every offset is
    // aligned and inside Vars, and every path is an f64 or an element of an [f64; N] (not of a
    // Vec or another indexable type)
    let _ = writeln!(s, "const _: () = {{");
    let _ = writeln!(s, "    let mut i = 0;");
    let _ = writeln!(s, "    while i < REAL_SLOT.len() {{");
    let _ = writeln!(s, "        let f = REAL_SLOT[i].field;");
    let _ = writeln!(
        s,
        "        assert!(f % core::mem::align_of::<f64>() == 0 && f + F64 <= core::mem::size_of::<Vars>());"
    );
    let _ = writeln!(s, "        i += 1;\n    }}\n}};");
    let _ = writeln!(s, "/// Never called: type-checks every Real's path as REAL_SLOT takes it.");
    let _ = writeln!(s, "#[allow(dead_code)]");
    let _ = writeln!(s, "fn real_slot_types(v: &Vars) {{");
    let _ = writeln!(s, "    fn array<const N: usize>(_: &[f64; N]) {{}}");
    let mut arrays: Vec<&str> = Vec::new();
    for r in vars.iter().filter(|r| r.v.ty == "Real") {
        match r.v.rust.strip_suffix(']').and_then(|p| p.rsplit_once('[')) {
            Some((array, _)) if !arrays.contains(&array) => {
                arrays.push(array);
                let _ = writeln!(s, "    array(&v.{array});");
            }
            Some(_) => {}
            None => {
                let _ = writeln!(s, "    let _: &f64 = &v.{};", r.v.rust);
            }
        }
    }
    let _ = writeln!(s, "}}");
    // get
    for ty in TYPES {
        let lower = ty.to_lowercase();
        let rt = rust_ty(ty);
        let _ = writeln!(s, "/// Value of the {ty} variable at index `i` of VARIABLES.");
        let lt = if ty == "String" { "<'a>(v: &'a Vars, i: usize) -> &'a str" } else { "(v: &Vars, i: usize) -> " };
        if ty == "String" {
            let _ = writeln!(s, "pub fn get_{lower}{lt} {{");
        } else {
            let _ = writeln!(s, "pub fn get_{lower}{lt}{rt} {{");
        }
        let _ = writeln!(s, "    match i {{");
        for (i, r) in vars.iter().enumerate().filter(|(_, r)| r.v.ty == ty) {
            // Integer fields may be usize (sizes) in the model: cast; the range was checked before.
            let e = match ty {
                "String" => format!("v.{}.as_str()", r.v.rust),
                "Integer" => format!("v.{} as i32", r.v.rust),
                _ => format!("v.{}", r.v.rust),
            };
            let _ = writeln!(s, "        {i} => {e},");
        }
        let dflt = match ty {
            "Real" => "0.0",
            "Integer" => "0",
            "Boolean" => "false",
            _ => "\"\"",
        };
        let _ = writeln!(s, "        _ => {dflt},\n    }}\n}}");
    }
    // set
    for ty in TYPES {
        let lower = ty.to_lowercase();
        let rt = rust_ty(ty);
        let _ = writeln!(s, "/// Sets the {ty} variable at index `i` of VARIABLES.");
        let _ = writeln!(s, "pub fn set_{lower}(v: &mut Vars, i: usize, x: {rt}) {{");
        let _ = writeln!(s, "    match i {{");
        for (i, r) in vars.iter().enumerate().filter(|(_, r)| r.v.ty == ty) {
            let e = match ty {
                "String" => "x.to_owned()",
                "Integer" => "x as _",
                _ => "x",
            };
            let _ = writeln!(s, "        {i} => v.{} = {e},", r.v.rust);
        }
        let _ = writeln!(s, "        _ => {{}}\n    }}\n}}");
    }
    // defaults
    let _ = writeln!(s, "/// Sets every input and parameter to its start value (params/default.toml for parameters).");
    let _ = writeln!(s, "pub fn set_start_values(v: &mut Vars) {{");
    for r in vars {
        if let Some(st) = &r.start {
            let e = match r.v.ty.as_str() {
                "Real" => format!("{}_f64", st),
                "Integer" => format!("{st} as _"),
                "Boolean" => st.clone(),
                _ => format!("{st:?}.to_owned()"),
            };
            let _ = writeln!(s, "    v.{} = {e};", r.v.rust);
        }
    }
    let _ = writeln!(s, "}}");
    s
}

/// The outputs `Model::refresh_detail_outputs` writes, which the FMI layer computes only when one
/// of them is read (`RealSlot::deferred`); `deferred_outputs_are_the_detail_refresh` checks the
/// list against what that function writes.
const DEFERRED_OUTPUTS: [&str; 13] = [
    "outputs.motor_torque",
    "outputs.motor_speed",
    "outputs.motor_power_loss",
    "outputs.power_loss",
    "outputs.loss_energy",
    "outputs.battery_power",
    "outputs.battery_energy",
    "outputs.battery_soc",
    "outputs.battery_voltage",
    "outputs.battery_current",
    "outputs.battery_power_loss",
    "outputs.battery_discharge_limit",
    "outputs.battery_charge_limit",
];

fn cap(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn html(vars: &[Resolved], guid: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>EvPropulsion FMU</title>\n<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 6px;font-size:90%}}th{{background:#eee}}</style></head><body>"
    );
    let _ = writeln!(s, "<h1>EvPropulsion</h1><p>FMI 2.0 co-simulation FMU of a modular electric-vehicle propulsion system. GUID {{{guid}}}. Signs: ISO 8855 (x forward, y left, z up); wheel order FL, FR, RL, RR.</p>");
    let _ = writeln!(s, "<p>Parameter files ship in <code>resources/params/</code>; pick one with the String parameter <code>ParamsFile</code>. Values set by the host override the file.</p>");
    for (title, caus) in [("Inputs", "input"), ("Outputs", "output"), ("Parameters", "parameter")] {
        let _ = writeln!(s, "<h2>{title}</h2><table><tr><th>name</th><th>type</th><th>variability</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>");
        for r in vars.iter().filter(|r| r.v.causality == caus) {
            let (b_min, b_max) = bound_texts(&r.v);
            let _ = writeln!(
                s,
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                html_escape(&r.v.name),
                r.v.ty,
                r.v.variability,
                html_escape(r.v.unit.as_deref().unwrap_or("")),
                html_escape(r.start.as_deref().unwrap_or("")),
                b_min,
                b_max,
                html_escape(&r.v.description)
            );
        }
        let _ = writeln!(s, "</table>");
    }
    let _ = writeln!(s, "</body></html>");
    s
}

/// The min and max as the docs show them: an exclusive bound is marked "(excl.)".
fn bound_texts(v: &Var) -> (String, String) {
    let (lo, hi) = exclusive(v);
    let text = |x: &Option<toml::Value>, excl: bool| match x {
        Some(x) if excl => format!("{x} (excl.)"),
        Some(x) => x.to_string(),
        None => String::new(),
    };
    (text(&v.min, lo), text(&v.max, hi))
}

fn markdown(vars: &[Resolved]) -> String {
    let mut s = String::from(
        "<!-- Generated from modelDescription/variables.toml and params/default.toml by build.rs; `make docs` rewrites it. -->\n# EvPropulsion variable reference\n",
    );
    for (title, caus) in [("Inputs", "input"), ("Outputs", "output"), ("Parameters", "parameter")] {
        let _ = writeln!(s, "\n## {title}\n\n| name | type | variability | unit | start | min | max | description |\n|---|---|---|---|---|---|---|---|");
        for r in vars.iter().filter(|r| r.v.causality == caus) {
            let (b_min, b_max) = bound_texts(&r.v);
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} | {} |",
                r.v.name,
                r.v.ty,
                r.v.variability,
                r.v.unit.as_deref().unwrap_or(""),
                r.start.as_deref().unwrap_or(""),
                b_min,
                b_max,
                r.v.description.replace('|', "\\|")
            );
        }
    }
    s
}
