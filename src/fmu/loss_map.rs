//! Loss-map files (`PTparams.<Axle>.Motor.LossMap`): TOML tables read like parameter files
//! (the same path rules, [`super::params::read_file`], and the same bounded reads).
//!
//! ```toml
//! torque = [-1.0, -0.5, 0.0, 0.5, 1.0]   # shares of T_max_EM, negative = generating
//! speed = [0.0, 0.25, 0.5, 0.75, 1.0]    # shares of w_max_EM
//! loss = [                                # shares of P_max_EM, one row per torque node
//!     [0.0, 0.01, 0.02, 0.03, 0.04],
//!     …
//! ]
//! ```
//!
//! The model never reads files: the interface loads every named map into the variables before
//! the model is built ([`load`]), and checks a name as soon as it is set ([`check`]).

use std::path::Path;

use super::params::read_file;
use crate::model::powertrain::loss_map::LossMap;
use crate::model::Vars;

/// The map in the TOML text `text` (from `origin`, for messages).
pub fn parse(text: &str, origin: &str) -> Result<LossMap, String> {
    let t: toml::Table =
        text.parse().map_err(|e: toml::de::Error| format!("{origin}: not valid TOML: {}", e.message()))?;
    let numbers = |key: &str, v: &toml::Value| -> Result<Vec<f64>, String> {
        let a = v.as_array().ok_or_else(|| format!("{origin}: {key} must be an array of numbers"))?;
        a.iter()
            .map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| format!("{origin}: {key} must hold numbers only"))
    };
    for k in t.keys() {
        if !matches!(k.as_str(), "torque" | "speed" | "loss") {
            return Err(format!("{origin}: unknown key {k} (a loss map has torque, speed and loss)"));
        }
    }
    let get = |key: &str| t.get(key).ok_or_else(|| format!("{origin}: {key} is missing"));
    let torque = numbers("torque", get("torque")?)?;
    let speed = numbers("speed", get("speed")?)?;
    let rows = get("loss")?.as_array().ok_or_else(|| format!("{origin}: loss must be an array of rows"))?;
    let mut loss = Vec::with_capacity(torque.len() * speed.len());
    for (j, row) in rows.iter().enumerate() {
        let r = numbers(&format!("loss row {}", j + 1), row)?;
        if r.len() != speed.len() {
            return Err(format!(
                "{origin}: loss row {} has {} values, speed has {} nodes",
                j + 1,
                r.len(),
                speed.len()
            ));
        }
        loss.extend(r);
    }
    LossMap::new(torque, speed, loss).map_err(|e| format!("{origin}: {e}"))
}

/// Reads and parses the map named `name` ("" = lossless).
pub fn read(name: &str, resources: Option<&Path>) -> Result<LossMap, String> {
    if name.is_empty() {
        return Ok(LossMap::default());
    }
    let (text, origin) = read_file(name, resources)?;
    parse(&text, &origin)
}

/// Checks that the map named `name` can be read and parsed (at the call that set it).
pub fn check(name: &str, resources: Option<&Path>) -> Result<(), String> {
    read(name, resources).map(|_| ())
}

/// Loads both axles' maps into `vars` from their file names; the message names the parameter.
pub fn load(vars: &mut Vars, resources: Option<&Path>) -> Result<(), String> {
    for (axle, a) in [("FrontAxle", &mut vars.params.front), ("RearAxle", &mut vars.params.rear)] {
        a.loss_map = read(&a.loss_map_file, resources).map_err(|e| format!("PTparams.{axle}.Motor.LossMap: {e}"))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_file_parses_and_errors_name_the_problem() {
        let ok = "torque = [-1, 0, 1]\nspeed = [0, 1]\nloss = [[0.01, 0.02], [0.0, 0.01], [0.01, 0.02]]\n";
        assert!(!parse(ok, "m.toml").unwrap().is_empty());
        let e = parse("torque = [-1, 1]\nspeed = [0, 1]\nloss = [[0.1, 0.1], [0.1]]\n", "m.toml").unwrap_err();
        assert_eq!(e, "m.toml: loss row 2 has 1 values, speed has 2 nodes");
        let e = parse("torque = [-1, 1]\nspeed = [0, 1]\n", "m.toml").unwrap_err();
        assert_eq!(e, "m.toml: loss is missing");
        let e = parse("torque = [-1, 1]\nspeed = [0, 1]\nloss = [[0.1, 0.1], [0.1, 0.1]]\nextra = 1\n", "m.toml")
            .unwrap_err();
        assert!(e.contains("unknown key extra"), "{e}");
        assert!(read("nope.toml", None).unwrap_err().contains("no parameter file"));
        assert_eq!(read("", None).unwrap(), LossMap::default());
    }

    #[test]
    fn the_shipped_pmsm_map_loads() {
        let m = read("loss_pmsm_100kw.toml", None).unwrap();
        assert!(!m.is_empty());
    }
}
