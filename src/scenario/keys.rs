//! Key paths into a scenario's TOML tree (`disturbance[0].profile.magnitude`): how sweeps,
//! `reproduce`, `push-tolerance` and `simulate` derive a scenario from another one.

use thiserror::Error;

/// A key path that cannot be read or set in a scenario.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KeyError {
    /// Not written as a key path.
    #[error("'{key}' is not a key path (like `disturbance[0].profile.magnitude`)")]
    Syntax {
        /// The key path as given.
        key: String,
    },
    /// An index that is not `[n]`.
    #[error("'{key}': '{index}' is not an index (an index is written [0])")]
    Index {
        /// The key path as given.
        key: String,
        /// What stood between the brackets.
        index: String,
    },
    /// An index into a list the scenario does not have.
    #[error("'{key}': the base scenario has no `{list}` list; give it the entry to vary (e.g. [[{list}]])")]
    NoList {
        /// The key path as given.
        key: String,
        /// The missing list.
        list: String,
    },
    /// An index into something that is not a list.
    #[error("'{key}': `{name}` is not a list")]
    NotAList {
        /// The key path as given.
        key: String,
        /// The field that is not a list.
        name: String,
    },
    /// An index past the end of a list.
    #[error("'{key}': `{list}` has {len} entries, there is no [{index}]")]
    NoEntry {
        /// The key path as given.
        key: String,
        /// The list.
        list: String,
        /// Its length.
        len: usize,
        /// The index asked for.
        index: usize,
    },
    /// A fraction for a field that takes whole numbers.
    #[error("'{key}' takes whole numbers; {value} is not one")]
    NotWhole {
        /// The key path.
        key: String,
        /// The value given.
        value: f64,
    },
    /// A key below a plain value.
    #[error("'{key}': `{name}` is a value, not a table")]
    NotATable {
        /// The key path as given.
        key: String,
        /// The field that holds a value.
        name: String,
    },
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq)]
pub enum KeySeg {
    /// A field of a table.
    Key(String),
    /// An entry of a list, 0-based.
    Index(usize),
}

/// Parse a key path: `disturbance[0].profile.magnitude`.
pub fn parse_key(key: &str) -> Result<Vec<KeySeg>, KeyError> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return Err(KeyError::Syntax { key: key.into() });
        }
        out.push(KeySeg::Key(name.to_string()));
        while !rest.is_empty() {
            let bad = |index: &str| KeyError::Index {
                key: key.into(),
                index: index.into(),
            };
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| bad(rest))?;
            let i: usize = rest[1..close].parse().map_err(|_| bad(&rest[1..close]))?;
            out.push(KeySeg::Index(i));
            rest = &rest[close + 1..];
        }
    }
    Ok(out)
}

/// Set `key` in a TOML tree to `v`, creating missing tables on the way.
pub fn set_key(root: &mut toml::Table, key: &str, v: toml::Value) -> Result<(), KeyError> {
    let segs = parse_key(key)?;
    let mut cur = root;
    let mut i = 0;
    loop {
        let KeySeg::Key(k) = &segs[i] else {
            unreachable!("a key path starts with a key")
        };
        if i + 1 == segs.len() {
            cur.insert(k.clone(), v);
            return Ok(());
        }
        if !cur.contains_key(k) && matches!(segs.get(i + 1), Some(KeySeg::Index(_))) {
            return Err(KeyError::NoList {
                key: key.into(),
                list: k.clone(),
            });
        }
        let mut item = cur
            .entry(k.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        i += 1;
        while let Some(KeySeg::Index(ix)) = segs.get(i) {
            let arr = item.as_array_mut().ok_or_else(|| KeyError::NotAList {
                key: key.into(),
                name: k.clone(),
            })?;
            let len = arr.len();
            item = arr.get_mut(*ix).ok_or_else(|| KeyError::NoEntry {
                key: key.into(),
                list: k.clone(),
                len,
                index: *ix,
            })?;
            i += 1;
            if i == segs.len() {
                *item = v;
                return Ok(());
            }
        }
        cur = item.as_table_mut().ok_or_else(|| KeyError::NotATable {
            key: key.into(),
            name: k.clone(),
        })?;
    }
}

/// A numeric value for a field that takes whole numbers: the integer it is (a float such as
/// `3.0` becomes `3`), or why not. Non-float values are returned as they are.
pub fn whole_number(key: &str, v: &toml::Value) -> Result<toml::Value, KeyError> {
    match v {
        toml::Value::Float(x) if x.fract() == 0.0 && x.abs() < 9.0e15 => {
            Ok(toml::Value::Integer(*x as i64))
        }
        toml::Value::Float(x) => Err(KeyError::NotWhole {
            key: key.into(),
            value: *x,
        }),
        other => Ok(other.clone()),
    }
}

/// The value at `key` in a TOML tree, if it is there.
pub fn get_key<'a>(root: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let segs = parse_key(key).ok()?;
    let mut cur: Option<&toml::Value> = None;
    for seg in &segs {
        cur = match (seg, cur) {
            (KeySeg::Key(k), None) => root.get(k),
            (KeySeg::Key(k), Some(v)) => v.as_table()?.get(k),
            (KeySeg::Index(i), Some(v)) => v.as_array()?.get(*i),
            (KeySeg::Index(_), None) => None,
        };
        cur?;
    }
    cur
}

/// A number as messages echo it ([`crate::disturbance::num`]).
pub use crate::disturbance::num;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_paths_set_nested_fields() {
        let mut t: toml::Table =
            toml::from_str("[[disturbance]]\nprofile = { kind = \"step\", magnitude = 1.0 }\n")
                .unwrap();
        set_key(
            &mut t,
            "disturbance[0].profile.magnitude",
            toml::Value::Float(-3.0),
        )
        .unwrap();
        set_key(&mut t, "observer.eps", toml::Value::Float(0.2)).unwrap();
        assert_eq!(
            t["disturbance"][0]["profile"]["magnitude"].as_float(),
            Some(-3.0)
        );
        assert_eq!(t["observer"]["eps"].as_float(), Some(0.2));
        assert_eq!(
            get_key(&t, "disturbance[0].profile.magnitude").and_then(|v| v.as_float()),
            Some(-3.0)
        );
        assert_eq!(get_key(&t, "disturbance[1].profile"), None);
        let e = set_key(&mut t, "disturbance[2].profile", toml::Value::Float(0.0)).unwrap_err();
        assert!(
            matches!(&e, KeyError::NoEntry { len: 1, index: 2, list, .. } if list == "disturbance"),
            "{e:?}"
        );
        assert!(e.to_string().contains("has 1 entries"), "{e}");
        let e = set_key(&mut t, "mismatch[0].mass", toml::Value::Float(1.2)).unwrap_err();
        assert!(
            matches!(&e, KeyError::NoList { list, .. } if list == "mismatch"),
            "{e:?}"
        );
        let e = set_key(&mut t, "observer.eps.x", toml::Value::Float(0.0)).unwrap_err();
        assert!(
            matches!(&e, KeyError::NotATable { name, .. } if name == "eps"),
            "{e:?}"
        );
        let e = set_key(&mut t, "observer[0]", toml::Value::Float(0.0)).unwrap_err();
        assert!(matches!(e, KeyError::NotAList { .. }), "{e:?}");
        assert!(matches!(parse_key("a..b"), Err(KeyError::Syntax { .. })));
        assert!(matches!(parse_key("a[x]"), Err(KeyError::Index { index, .. }) if index == "x"));
        assert!(matches!(parse_key("a[0"), Err(KeyError::Index { .. })));
        assert_eq!(
            whole_number("k", &toml::Value::Float(3.0)),
            Ok(toml::Value::Integer(3))
        );
        assert!(matches!(
            whole_number("k", &toml::Value::Float(2.5)),
            Err(KeyError::NotWhole { value, .. }) if value == 2.5
        ));
        assert!(matches!(
            whole_number("k", &toml::Value::Float(1e16)),
            Err(KeyError::NotWhole { .. })
        ));
    }
}
