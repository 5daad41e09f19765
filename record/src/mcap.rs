//! A generic MCAP file writer: channels with any schema and message encoding, messages as raw bytes with
//! their log and publish times in nanoseconds.

use crate::error::RecorderError;
use mcap::records::MessageHeader;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};

/// A channel's schema: its name (e.g. `sensor_msgs/msg/JointState`), encoding (`ros2msg` with message
/// encoding `cdr`, `jsonschema` with `json`) and data.
#[derive(Clone, Copy, Debug)]
pub struct Schema<'a> {
    pub name: &'a str,
    pub encoding: &'a str,
    pub data: &'a [u8],
}

impl Schema<'_> {
    /// No schema: the channel's messages describe themselves.
    pub const NONE: Schema<'static> = Schema {
        name: "",
        encoding: "",
        data: &[],
    };
}

/// A channel registered on a [`McapRecorder`] (the MCAP channel id).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u16);

impl ChannelId {
    /// The MCAP channel id.
    pub fn get(self) -> u16 {
        self.0
    }
}

/// Chunk compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// Uncompressed chunks (cheapest per message).
    None,
    /// zstd, single-threaded (about 4× smaller files for the tick channels).
    #[default]
    Zstd,
}

/// Options of a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecorderOptions {
    pub compression: Compression,
    /// Target uncompressed chunk size (bytes).
    pub chunk_size: u64,
    /// The MCAP header's profile (`""`, or e.g. `"ros2"` for a file of ROS 2 channels).
    pub profile: String,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            compression: Compression::Zstd,
            chunk_size: 1024 * 1024,
            profile: String::new(),
        }
    }
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RecorderStats {
    pub path: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    pub total_messages: u64,
    /// File size (bytes).
    pub bytes: u64,
    /// Messages a producer dropped because the writer's queue was full (0 for a recorder written directly).
    pub dropped: u64,
}

impl RecorderStats {
    /// Messages written on `topic` (0 for an unknown topic).
    pub fn count(&self, topic: &str) -> u64 {
        self.messages.get(topic).copied().unwrap_or(0)
    }
}

struct ChannelState {
    topic: String,
    sequence: u32,
    count: u64,
}

/// A generic MCAP file writer. Finalise it with [`McapRecorder::finish`]; a recorder dropped without it
/// still finalises the file (summary and footer), ignoring errors.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Indexed by channel id.
    channels: Vec<Option<ChannelState>>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("channels", &self.channels.iter().flatten().count())
            .finish()
    }
}

impl McapRecorder {
    /// Creates (truncates) `path` with the default options (zstd chunks).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        Self::create_with(path, &RecorderOptions::default())
    }

    /// Creates (truncates) `path`.
    pub fn create_with(
        path: impl AsRef<Path>,
        options: &RecorderOptions,
    ) -> Result<Self, RecorderError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| RecorderError::Create {
            path: path.clone(),
            source,
        })?;
        let mut opts = mcap::WriteOptions::new()
            .profile(options.profile.clone())
            .library(concat!("tspvc-record ", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(options.chunk_size.max(1)));
        opts = match options.compression {
            Compression::None => opts.compression(None),
            // Single-threaded: the writer already runs off the control loop, and the machine is small.
            Compression::Zstd => opts
                .compression(Some(mcap::Compression::Zstd))
                .compression_threads(0),
        };
        let writer = opts
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: "writing the header".into(),
                source,
            })?;
        Ok(McapRecorder {
            path,
            writer: Some(writer),
            channels: Vec::new(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Registers a channel with its schema ([`Schema::NONE`] for a schemaless channel, schema id 0, e.g.
    /// self-describing JSON). Registering identical content twice returns the same channel.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema: Schema,
        message_encoding: &str,
    ) -> Result<ChannelId, RecorderError> {
        self.add_channel_with_metadata(topic, schema, message_encoding, &BTreeMap::new())
    }

    /// A JSON channel with one of the project's JSON Schemas ([`crate::tick_schema`], a `SCHEMA_*` name; an
    /// unknown name registers the schema `{"type": "object"}`).
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema: &str,
    ) -> Result<ChannelId, RecorderError> {
        let data =
            crate::tick_schema(schema).unwrap_or_else(|| serde_json::json!({"type": "object"}));
        let data = data.to_string();
        let schema = Schema {
            name: schema,
            encoding: crate::SCHEMA_ENCODING_JSONSCHEMA,
            data: data.as_bytes(),
        };
        self.add_channel(topic, schema, crate::MESSAGE_ENCODING_JSON)
    }

    /// [`McapRecorder::add_channel`] with channel metadata (e.g. ROS 2 QoS profiles).
    pub fn add_channel_with_metadata(
        &mut self,
        topic: &str,
        schema: Schema,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<ChannelId, RecorderError> {
        let Schema {
            name: schema_name,
            encoding: schema_encoding,
            data: schema_data,
        } = schema;
        let path = &self.path;
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        let schema_id = if schema_name.is_empty() && schema_encoding.is_empty() {
            0
        } else {
            writer
                .add_schema(schema_name, schema_encoding, schema_data)
                .map_err(|source| RecorderError::Mcap {
                    path: path.clone(),
                    action: format!("adding schema {schema_name} ({schema_encoding}) for {topic}"),
                    source,
                })?
        };
        let id = writer
            .add_channel(schema_id, topic, message_encoding, metadata)
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: format!("adding channel {topic}"),
                source,
            })?;
        let i = usize::from(id);
        if self.channels.len() <= i {
            self.channels.resize_with(i + 1, || None);
        }
        if self.channels[i].is_none() {
            self.channels[i] = Some(ChannelState {
                topic: topic.to_owned(),
                sequence: 0,
                count: 0,
            });
        }
        Ok(ChannelId(id))
    }

    /// Writes one message on `channel`. Times are nanoseconds (the MCAP convention; for the study runs the
    /// simulated time since the start of the run).
    pub fn write(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecorderError> {
        let path = &self.path;
        let Some(state) = self
            .channels
            .get_mut(usize::from(channel.0))
            .and_then(Option::as_mut)
        else {
            return Err(RecorderError::UnknownChannel {
                path: path.clone(),
                channel: channel.0,
            });
        };
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: state.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        writer
            .write_to_known_channel(&header, data)
            .map_err(|source| RecorderError::Mcap {
                path: path.clone(),
                action: format!("writing a message on {}", state.topic),
                source,
            })?;
        state.sequence = state.sequence.wrapping_add(1);
        state.count += 1;
        Ok(())
    }

    /// Messages written so far on `channel`.
    pub fn message_count(&self, channel: ChannelId) -> u64 {
        self.channels
            .get(usize::from(channel.0))
            .and_then(Option::as_ref)
            .map_or(0, |c| c.count)
    }

    /// Writes the summary section and footer, flushes and closes the file.
    pub fn finish(mut self) -> Result<RecorderStats, RecorderError> {
        let path = self.path.clone();
        let mut writer = self
            .writer
            .take()
            .ok_or_else(|| RecorderError::Finished { path: path.clone() })?;
        writer.finish().map_err(|source| RecorderError::Mcap {
            path: path.clone(),
            action: "writing the summary and footer".into(),
            source,
        })?;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecorderError::Io {
                path: path.clone(),
                action: "flushing".into(),
                source: e.into_error(),
            })?;
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        let mut messages = BTreeMap::new();
        for c in self.channels.iter().flatten() {
            *messages.entry(c.topic.clone()).or_insert(0) += c.count;
        }
        Ok(RecorderStats {
            path,
            total_messages: messages.values().sum(),
            messages,
            bytes,
            dropped: 0,
        })
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if let Some(mut writer) = self.writer.take() {
            // Best effort: finalise so that the file stays readable; never panic here.
            let _ = std::panic::catch_unwind(AssertUnwindSafe(move || {
                let _ = writer.finish();
                let _ = writer.into_inner().into_inner();
            }));
        }
    }
}
