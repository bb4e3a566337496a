//! Reading the protobuf messages of a recording without compiled-in types: each channel's
//! schema (a `FileDescriptorSet`, stored in the file) is decoded once with `prost-reflect`,
//! and fields are read by name. A field the writer left out (proto3: zero, empty) reads as its
//! default, as protobuf defines it.

use std::collections::HashMap;

use glam::DVec3;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage, Value};

/// One decoded message, read by field name.
pub struct Msg(pub DynamicMessage);

impl Msg {
    fn field(&self, name: &str) -> Result<Value, String> {
        self.0
            .get_field_by_name(name)
            .map(|v| v.into_owned())
            .ok_or_else(|| format!("no field `{name}` in {}", self.0.descriptor().full_name()))
    }

    /// A `double` field.
    pub fn f64(&self, name: &str) -> Result<f64, String> {
        match self.field(name)? {
            Value::F64(v) => Ok(v),
            v => Err(format!("field `{name}` is not a double: {v:?}")),
        }
    }

    /// An optional `double` field: none when absent.
    pub fn opt_f64(&self, name: &str) -> Result<Option<f64>, String> {
        if self.0.has_field_by_name(name) {
            self.f64(name).map(Some)
        } else {
            Ok(None)
        }
    }

    /// A `uint32` field.
    pub fn u32(&self, name: &str) -> Result<u32, String> {
        match self.field(name)? {
            Value::U32(v) => Ok(v),
            v => Err(format!("field `{name}` is not a uint32: {v:?}")),
        }
    }

    /// An enum field's number.
    pub fn enum_number(&self, name: &str) -> Result<i32, String> {
        match self.field(name)? {
            Value::EnumNumber(v) => Ok(v),
            v => Err(format!("field `{name}` is not an enum: {v:?}")),
        }
    }

    /// A `string` field.
    pub fn string(&self, name: &str) -> Result<String, String> {
        match self.field(name)? {
            Value::String(v) => Ok(v),
            v => Err(format!("field `{name}` is not a string: {v:?}")),
        }
    }

    /// A `Vector3`-like message field (x, y, z doubles).
    pub fn vec3(&self, name: &str) -> Result<DVec3, String> {
        match self.field(name)? {
            Value::Message(m) => vec3_of(&Msg(m)),
            v => Err(format!("field `{name}` is not a message: {v:?}")),
        }
    }

    /// A repeated message field.
    pub fn messages(&self, name: &str) -> Result<Vec<Msg>, String> {
        match self.field(name)? {
            Value::List(items) => items
                .into_iter()
                .map(|v| match v {
                    Value::Message(m) => Ok(Msg(m)),
                    v => Err(format!("field `{name}` holds a non-message: {v:?}")),
                })
                .collect(),
            v => Err(format!("field `{name}` is not repeated: {v:?}")),
        }
    }

    /// A repeated `Vector3`-like field.
    pub fn vec3s(&self, name: &str) -> Result<Vec<DVec3>, String> {
        self.messages(name)?.iter().map(vec3_of).collect()
    }
}

fn vec3_of(m: &Msg) -> Result<DVec3, String> {
    Ok(DVec3::new(m.f64("x")?, m.f64("y")?, m.f64("z")?))
}

/// Message descriptors by MCAP schema id, decoded on first use.
#[derive(Default)]
pub struct Schemas(HashMap<u16, MessageDescriptor>);

impl Schemas {
    /// Decodes `data` with the schema of `channel`.
    pub fn decode(&mut self, channel: &mcap::Channel<'_>, data: &[u8]) -> Result<Msg, String> {
        let Some(schema) = channel.schema.as_ref() else {
            return Err(format!("channel {} has no schema", channel.topic));
        };
        if schema.encoding != "protobuf" || channel.message_encoding != "protobuf" {
            return Err(format!(
                "channel {} is `{}` with a `{}` schema, not protobuf: recorded by an older quadswarm (re-record the run)",
                channel.topic, channel.message_encoding, schema.encoding
            ));
        }
        let desc = match self.0.get(&schema.id) {
            Some(d) => d.clone(),
            None => {
                let pool = DescriptorPool::decode(schema.data.as_ref())
                    .map_err(|e| format!("schema {}: {e}", schema.name))?;
                let d = pool
                    .get_message_by_name(&schema.name)
                    .ok_or_else(|| format!("schema {} does not define itself", schema.name))?;
                self.0.insert(schema.id, d.clone());
                d
            }
        };
        DynamicMessage::decode(desc, data)
            .map(Msg)
            .map_err(|e| format!("bad message on {}: {e}", channel.topic))
    }
}
