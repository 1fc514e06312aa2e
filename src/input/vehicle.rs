//! A vehicle document, one format for the command line and the service: every parameter
//! (a `VehicleParams`, as `quakedrive presets` prints each), or the body of
//! `POST /v1/vehicles`, `{"name", "base", "params"}` (a vehicle to start from and the
//! fields that change, as a JSON merge patch, RFC 7396), or a list of either (what
//! `presets` prints), one of which is picked by its name.

use serde_json::Value;

use crate::sim::VehicleParams;

/// RFC 7396: objects merge key by key, `null` removes, anything else replaces.
pub fn merge_patch(target: &mut Value, patch: &Value) {
    match (target, patch) {
        (Value::Object(t), Value::Object(p)) => {
            for (k, v) in p {
                if v.is_null() {
                    t.remove(k);
                } else {
                    merge_patch(t.entry(k.clone()).or_insert(Value::Null), v);
                }
            }
        }
        (t, p) => *t = p.clone(),
    }
}

/// The vehicle of `document`: the one named `pick` where it is a list (or the only one).
/// `base` gives the parameters of a `base` name (presets; the service also knows the
/// tenant's vehicles). The error names what is wrong, as `[1].params.body_mass_kg: ...`.
pub fn read(
    document: &Value,
    pick: Option<&str>,
    base: &dyn Fn(&str) -> Option<VehicleParams>,
) -> Result<VehicleParams, String> {
    if let Value::Array(items) = document {
        let name_of = |v: &Value| {
            v.get("name")
                .and_then(Value::as_str)
                .map(str::to_owned)
                .unwrap_or_default()
        };
        let names: Vec<String> = items.iter().map(name_of).collect();
        let index = match pick {
            Some(p) => names.iter().position(|n| n == p).ok_or_else(|| {
                format!("no vehicle named `{p}` in the list ({})", names.join(", "))
            })?,
            None if items.len() == 1 => 0,
            None => {
                return Err(format!(
                    "a list of {} vehicles ({}): name one, as FILE#{}",
                    items.len(),
                    names.join(", "),
                    names.first().map_or("NAME", String::as_str)
                ))
            }
        };
        return read(&items[index], None, base).map_err(|e| format!("[{index}]{e}"));
    }
    if let Some(p) = pick {
        let name = document.get("name").and_then(Value::as_str);
        if name != Some(p) {
            return Err(format!(
                "#{p}: the document is one vehicle, named `{}`",
                name.unwrap_or("")
            ));
        }
    }
    let params = match document.get("params") {
        // The service's form: a base and what changes, or every parameter under `params`.
        Some(patch) => {
            let name = document.get("name").cloned();
            let mut merged = match document.get("base") {
                None | Some(Value::Null) => patch.clone(),
                Some(Value::String(b)) => {
                    let mut start = serde_json::to_value(
                        base(b).ok_or_else(|| format!(".base: no vehicle `{b}`"))?,
                    )
                    .map_err(|e| e.to_string())?;
                    merge_patch(&mut start, patch);
                    start
                }
                Some(other) => return Err(format!(".base: a vehicle's name, not {other}")),
            };
            if let (Some(obj), Some(name)) = (merged.as_object_mut(), name) {
                obj.insert("name".into(), name);
            }
            serde_json::from_value::<VehicleParams>(merged).map_err(|e| format!(".params: {e}"))?
        }
        None => serde_json::from_value::<VehicleParams>(document.clone())
            .map_err(|e| format!(": {e}"))?,
    };
    params.validate().map_err(|e| format!(": {e}"))?;
    Ok(params)
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::{merge_patch, read};
    use crate::sim::{Preset, VehicleParams};

    fn presets(name: &str) -> Option<VehicleParams> {
        Preset::from_name(name).map(VehicleParams::preset)
    }

    #[test]
    fn merge_patch_follows_rfc_7396() {
        // The RFC's own example (section 3).
        let mut target = json!({"title": "Goodbye!", "author": {"givenName": "John", "familyName": "Doe"},
                                "tags": ["example", "sample"], "content": "This will be unchanged"});
        let patch = json!({"title": "Hello!", "phoneNumber": "+01-123-456-7890",
                           "author": {"familyName": null}, "tags": ["example"]});
        merge_patch(&mut target, &patch);
        assert_eq!(
            target,
            json!({"title": "Hello!", "author": {"givenName": "John"}, "tags": ["example"],
                                   "content": "This will be unchanged", "phoneNumber": "+01-123-456-7890"})
        );
    }

    #[test]
    fn every_form_reads_and_errors_name_the_place() {
        let bus = VehicleParams::preset(Preset::Bus);
        let all: Vec<VehicleParams> = Preset::ALL.into_iter().map(VehicleParams::preset).collect();
        let list = serde_json::to_value(&all).unwrap();
        assert_eq!(read(&list, Some("bus"), &presets).unwrap(), bus);
        let e = read(&list, None, &presets).unwrap_err();
        assert!(
            e.contains("a list of 3 vehicles (car, bus, truck): name one, as FILE#car"),
            "{e}"
        );
        let e = read(&list, Some("tram"), &presets).unwrap_err();
        assert!(e.contains("no vehicle named `tram`"), "{e}");
        let one = serde_json::to_value(&bus).unwrap();
        assert_eq!(read(&one, None, &presets).unwrap(), bus);
        // The service's body: a base and what changes.
        let heavy =
            json!({"name": "heavy-bus", "base": "bus", "params": {"body_mass_kg": 15000.0}});
        let got = read(&heavy, None, &presets).unwrap();
        assert_eq!(got.name, "heavy-bus");
        assert_eq!(got.body_mass_kg, 15000.0);
        assert_eq!(got.track_width_m, bus.track_width_m);
        let e = read(
            &json!({"name": "x", "base": "tram", "params": {}}),
            None,
            &presets,
        )
        .unwrap_err();
        assert_eq!(e, ".base: no vehicle `tram`");
        let e = read(
            &json!([heavy, {"name": "y", "base": "car", "params": {"body_mass_kg": -1.0}}]),
            Some("y"),
            &presets,
        )
        .unwrap_err();
        assert!(e.starts_with("[1]: ") && e.contains("body_mass_kg"), "{e}");
    }
}
