//! Floats whose non-finite value means "none" (the `serde` feature): JSON has no NaN
//! and no infinity (serde_json writes them as `null` and refuses to read that back
//! into a float), so such a field is stored as an optional number, `null` for the
//! non-finite value it stands for.

/// NaN (not applicable) as `null`.
pub(crate) mod nan_as_none {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, serializer: S) -> Result<S::Ok, S::Error> {
        (!v.is_nan()).then_some(*v).serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
    }
}

/// +infinity (not reached yet) as `null`.
pub(crate) mod infinity_as_none {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, serializer: S) -> Result<S::Ok, S::Error> {
        (*v != f64::INFINITY).then_some(*v).serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::INFINITY))
    }
}
