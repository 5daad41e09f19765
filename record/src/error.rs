//! The recorder's errors: every message names the file and what failed.

use std::path::PathBuf;

/// A recording failure. Every message names the file and what failed.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("MCAP file {}: cannot create the file: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("MCAP file {}: {action} failed: {source}", path.display())]
    Mcap {
        path: PathBuf,
        action: String,
        source: mcap::McapError,
    },
    #[error("MCAP file {}: {action} failed: {source}", path.display())]
    Io {
        path: PathBuf,
        action: String,
        source: std::io::Error,
    },
    #[error("MCAP file {}: serialising a message for {topic} failed: {source}", path.display())]
    Serialize {
        path: PathBuf,
        topic: String,
        source: serde_json::Error,
    },
    #[error("MCAP file {}: channel id {channel} was not added to this recorder", path.display())]
    UnknownChannel { path: PathBuf, channel: u16 },
    #[error("MCAP file {}: the recorder is already finished", path.display())]
    Finished { path: PathBuf },
    #[error(
        "MCAP file {}: the writer thread has stopped (join its handle for the cause)",
        path.display()
    )]
    WriterStopped { path: PathBuf },
    #[error("MCAP file {}: the writer thread panicked", path.display())]
    WriterPanicked { path: PathBuf },
}
