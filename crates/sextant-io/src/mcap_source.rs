//! Raw messages out of rosbag2 MCAP bags (a folder with `metadata.yaml` and `.mcap`
//! files, or a lone `.mcap`), streamed in file order with Foxglove's `mcap` crate
//! (zstd and lz4 chunks). Memory holds one chunk at a time, never the file.

use crate::recording::{RawMessage, RawSource, RecordingError};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The `.mcap` files of a rosbag2 folder in their recorded order (metadata.yaml's
/// `relative_file_paths`; without metadata.yaml, every `.mcap` file sorted by name), or
/// the lone file.
pub fn mcap_files(path: &Path) -> Result<Vec<PathBuf>, RecordingError> {
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let meta = path.join("metadata.yaml");
    if meta.is_file() {
        let info = crate::rosbag2::read_metadata(&meta)?;
        if info.storage_identifier != "mcap" {
            return Err(RecordingError::Unsupported {
                path: path.to_path_buf(),
                what: format!(
                    "rosbag2 storage `{}` (only mcap; convert with `ros2 bag convert`)",
                    info.storage_identifier
                ),
            });
        }
        let files: Vec<PathBuf> = info
            .relative_file_paths
            .iter()
            .map(|f| path.join(f))
            .collect();
        if !files.is_empty() {
            return Ok(files);
        }
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(RecordingError::UnknownFormat {
            path: path.to_path_buf(),
            reason: "a folder without metadata.yaml or .mcap files".into(),
        });
    }
    Ok(files)
}

/// Topics and types from the summary section of an MCAP file, if it has a readable one.
pub fn summary_topics(path: &Path) -> Option<Vec<(String, String)>> {
    let mut file = File::open(path).ok()?;
    let mut reader = mcap::sans_io::SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            mcap::sans_io::SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            mcap::sans_io::SummaryReadEvent::SeekRequest(to) => {
                reader.notify_seeked(file.seek(to).ok()?);
            }
        }
    }
    let summary = reader.finish()?;
    let mut topics: Vec<(String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let ty = c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            (c.topic.clone(), crate::ros_msg::normalize_type(&ty))
        })
        .collect();
    topics.sort();
    topics.dedup();
    Some(topics)
}

/// Streams messages of one or more MCAP files.
pub struct McapSource {
    files: VecDeque<PathBuf>,
    current: Option<(PathBuf, mcap::io::MessageReader<BufReader<File>>)>,
    failed: bool,
}

impl McapSource {
    /// Opens a rosbag2 folder or a lone `.mcap`.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let files = mcap_files(path)?;
        for f in &files {
            if !f.is_file() {
                return Err(RecordingError::Io {
                    path: f.clone(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "listed in metadata.yaml but missing",
                    ),
                });
            }
        }
        Ok(Self {
            files: files.into(),
            current: None,
            failed: false,
        })
    }

    /// Topics of every file's summary; `None` when a file has no readable summary.
    pub fn topics(path: &Path) -> Option<Vec<(String, String)>> {
        let mut all = Vec::new();
        for f in mcap_files(path).ok()? {
            all.extend(summary_topics(&f)?);
        }
        all.sort();
        all.dedup();
        Some(all)
    }
}

impl RawSource for McapSource {
    fn next_raw(&mut self) -> Option<Result<RawMessage, RecordingError>> {
        if self.failed {
            return None;
        }
        loop {
            if self.current.is_none() {
                let path = self.files.pop_front()?;
                let file = match File::open(&path) {
                    Ok(f) => f,
                    Err(source) => {
                        self.failed = true;
                        return Some(Err(RecordingError::Io { path, source }));
                    }
                };
                // A corrupt length must not make the reader allocate without bound: no record
                // is longer than a generous multiple of the file (chunks compress).
                let len = file.metadata().map_or(0, |m| m.len());
                let limit = len.saturating_mul(16).clamp(64 << 20, 1 << 30) as usize;
                let options =
                    mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit);
                let reader = mcap::io::MessageReader::new_with_options(
                    BufReader::with_capacity(1 << 20, file),
                    options,
                );
                self.current = Some((path, reader));
            }
            let (path, reader) = self.current.as_mut().expect("set above");
            match reader.next() {
                None => self.current = None,
                Some(Ok(m)) => {
                    let (type_name, encoding) = (
                        m.channel
                            .schema
                            .as_ref()
                            .map(|s| crate::ros_msg::normalize_type(&s.name))
                            .unwrap_or_default(),
                        m.channel.message_encoding.clone(),
                    );
                    return Some(Ok(RawMessage {
                        topic: Arc::from(m.channel.topic.as_str()),
                        type_name: Arc::from(type_name.as_str()),
                        encoding: Arc::from(encoding.as_str()),
                        log_time_ns: m.log_time,
                        data: m.data.into_owned(),
                    }));
                }
                Some(Err(e)) => {
                    self.failed = true;
                    return Some(Err(RecordingError::Container {
                        path: path.clone(),
                        message: e.to_string(),
                    }));
                }
            }
        }
    }

    fn wire(&self) -> crate::cdr::Wire {
        crate::cdr::Wire::Cdr
    }
}
