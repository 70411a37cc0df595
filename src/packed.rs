//! Bulk values of a checkpoint as one TOML string: postcard bytes (serde's compact binary
//! format) in base64, for `#[serde(with = "crate::packed")]`. Every f64 is kept bit for bit (as
//! its 8 bytes), and reading a checkpoint of 10^6 spheres needs memory of the order of its size
//! instead of a TOML value per number.
//!
//! Reading also accepts the value written out in full (a table or an array, as checkpoints of
//! format 2 hold it), so older checkpoints resume.

use std::fmt;
use std::marker::PhantomData;

use base64::engine::general_purpose::STANDARD;
use base64::Engine as _;
use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{self, DeserializeOwned, MapAccess, SeqAccess, Visitor};
use serde::{Deserializer, Serialize, Serializer};

pub fn serialize<T: Serialize, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    let bytes = postcard::to_allocvec(value).map_err(serde::ser::Error::custom)?;
    s.serialize_str(&STANDARD.encode(bytes))
}

pub fn deserialize<'de, T: DeserializeOwned, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    d.deserialize_any(Packed(PhantomData))
}

struct Packed<T>(PhantomData<T>);

impl<'de, T: DeserializeOwned> Visitor<'de> for Packed<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a packed value (base64 text), or the value written out")
    }

    fn visit_str<E: de::Error>(self, text: &str) -> Result<T, E> {
        let bytes = STANDARD
            .decode(text)
            .map_err(|e| E::custom(format!("packed value: not base64 ({e})")))?;
        postcard::from_bytes(&bytes).map_err(|e| E::custom(format!("packed value: {e}")))
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
        T::deserialize(MapAccessDeserializer::new(map))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<T, A::Error> {
        T::deserialize(SeqAccessDeserializer::new(seq))
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Holder {
        #[serde(with = "super")]
        values: Vec<f64>,
        #[serde(with = "super")]
        inner: Inner,
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Inner {
        n: u32,
        x: Option<f64>,
    }

    #[test]
    fn packed_values_come_back_bit_for_bit_and_written_out_ones_are_read() {
        let values = vec![0.1, -0.0, f64::MIN_POSITIVE, 1.0 / 3.0, f64::MAX, 5e-324];
        let h = Holder {
            values: values.clone(),
            inner: Inner { n: 7, x: Some(0.7) },
        };
        let text = toml::to_string(&h).unwrap();
        assert!(!text.contains('['), "not packed: {text}");
        let back: Holder = toml::from_str(&text).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.values), bits(&values));
        assert_eq!(back.inner, h.inner);
        let plain: Holder = toml::from_str("values = [0.5, 2.0]\n[inner]\nn = 3\n").unwrap();
        assert_eq!(plain.values, [0.5, 2.0]);
        assert_eq!(plain.inner, Inner { n: 3, x: None });
        let err = toml::from_str::<Holder>("values = \"not*base64\"\ninner = \"AA\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("not base64"), "{err}");
    }
}
