//! ROS 1 bags, format 2.0, read as a stream of raw messages (our own reader: the format is
//! small, and a reader of our own is easy to keep panic-free on corrupt input).
//!
//! A bag is `#ROSBAG V2.0\n` then records: `u32 header_len`, header fields (`u32 len`,
//! `name=value`), `u32 data_len`, data. The records used: bag header (op 0x03: where the
//! index section starts), chunk (0x05: `compression` none / bz2 / lz4 and the
//! uncompressed `size`; its data holds connection and message records), connection (0x07:
//! `conn`, `topic`; data = `type`, `md5sum`, `message_definition`, ...) and message data
//! (0x02: `conn`, `time`). Index records (0x04, 0x06) are skipped. Records are read in
//! file order, one chunk in memory at a time.

use crate::cdr::Wire;
use crate::recording::{RawMessage, RawSource, RecordingError};
use std::collections::{HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const OP_MSG_DATA: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CHUNK_INFO: u8 = 0x06;
const OP_CONNECTION: u8 = 0x07;
/// Largest record header or decompressed chunk we accept (corrupt lengths stop here).
const MAX_RECORD: u64 = 1 << 30;

#[derive(Debug, Clone)]
struct Connection {
    topic: Arc<str>,
    type_name: Arc<str>,
}

/// Header fields of one record.
fn parse_fields(buf: &[u8]) -> Option<HashMap<&str, &[u8]>> {
    let mut fields = HashMap::new();
    let mut rest = buf;
    while !rest.is_empty() {
        let (len, tail) = rest.split_first_chunk::<4>()?;
        let len = u32::from_le_bytes(*len) as usize;
        if len > tail.len() {
            return None;
        }
        let (field, tail) = tail.split_at(len);
        let eq = field.iter().position(|&b| b == b'=')?;
        let name = std::str::from_utf8(&field[..eq]).ok()?;
        fields.insert(name, &field[eq + 1..]);
        rest = tail;
    }
    Some(fields)
}

fn u32_field(fields: &HashMap<&str, &[u8]>, name: &str) -> Option<u32> {
    Some(u32::from_le_bytes(
        fields.get(name)?.get(..4)?.try_into().ok()?,
    ))
}

fn u64_field(fields: &HashMap<&str, &[u8]>, name: &str) -> Option<u64> {
    Some(u64::from_le_bytes(
        fields.get(name)?.get(..8)?.try_into().ok()?,
    ))
}

fn str_field<'a>(fields: &HashMap<&str, &'a [u8]>, name: &str) -> Option<&'a str> {
    std::str::from_utf8(fields.get(name)?).ok()
}

fn connection_of(fields: &HashMap<&str, &[u8]>, data: &[u8]) -> Option<(u32, Connection)> {
    let conn = u32_field(fields, "conn")?;
    let topic = str_field(fields, "topic")?;
    let inner = parse_fields(data)?;
    let ty = str_field(&inner, "type").unwrap_or("");
    Some((
        conn,
        Connection {
            topic: Arc::from(topic),
            type_name: Arc::from(crate::ros_msg::normalize_type(ty).as_str()),
        },
    ))
}

/// A record: its header fields (unparsed) and its data.
type Record = (Vec<u8>, Vec<u8>);

/// One record read from a byte stream.
fn read_record<R: Read>(r: &mut R, limit: u64) -> Result<Option<Record>, String> {
    let mut len = [0u8; 4];
    match r.read(&mut len[..1]) {
        Ok(0) => return Ok(None),
        Ok(_) => {}
        Err(e) => return Err(e.to_string()),
    }
    r.read_exact(&mut len[1..]).map_err(|e| e.to_string())?;
    let header_len = u32::from_le_bytes(len) as u64;
    if header_len > limit.min(MAX_RECORD) {
        return Err(format!("record header of {header_len} bytes"));
    }
    let mut header = vec![0u8; header_len as usize];
    r.read_exact(&mut header).map_err(|e| e.to_string())?;
    r.read_exact(&mut len).map_err(|e| e.to_string())?;
    let data_len = u32::from_le_bytes(len) as u64;
    if data_len > limit.min(MAX_RECORD) {
        return Err(format!("record data of {data_len} bytes"));
    }
    let mut data = Vec::new();
    r.take(data_len)
        .read_to_end(&mut data)
        .map_err(|e| e.to_string())?;
    if data.len() as u64 != data_len {
        return Err("record data ends early".into());
    }
    Ok(Some((header, data)))
}

/// Streams the messages of a ROS 1 bag.
pub struct Ros1Source {
    path: PathBuf,
    file: BufReader<File>,
    file_len: u64,
    connections: HashMap<u32, Connection>,
    queue: VecDeque<RawMessage>,
    /// Where the index section starts (connection and chunk-info records); `u64::MAX`
    /// when the header's `index_pos` does not lead to one (the data is read to the end).
    index_pos: u64,
    /// The index section read to its end, so its connections list every topic.
    index_complete: bool,
    failed: bool,
    pending: Option<RecordingError>,
}

impl Ros1Source {
    /// Opens a bag and reads its header record.
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let container = |message: String| RecordingError::Container {
            path: path.to_path_buf(),
            message,
        };
        let file = File::open(path).map_err(io)?;
        let file_len = file.metadata().map_err(io)?.len();
        let mut file = BufReader::with_capacity(1 << 20, file);
        let mut magic = [0u8; 13];
        file.read_exact(&mut magic).map_err(io)?;
        if magic != MAGIC {
            return Err(container("not a ROS 1 bag (format 2.0)".into()));
        }
        let (header, _) = read_record(&mut file, file_len)
            .map_err(container)?
            .ok_or_else(|| container("no bag header record".into()))?;
        let fields = parse_fields(&header).ok_or_else(|| container("bad bag header".into()))?;
        if fields.get("op").and_then(|o| o.first()) != Some(&OP_BAG_HEADER) {
            return Err(container("first record is not the bag header".into()));
        }
        let index_pos = u64_field(&fields, "index_pos").unwrap_or(0);
        let mut me = Self {
            path: path.to_path_buf(),
            file,
            file_len,
            connections: HashMap::new(),
            queue: VecDeque::new(),
            index_pos: if index_pos > 13 && index_pos < file_len {
                index_pos
            } else {
                u64::MAX
            },
            index_complete: false,
            failed: false,
            pending: None,
        };
        // Connections are listed in the index section; a truncated bag has none there
        // and relies on the copies inside its chunks. An `index_pos` whose first record
        // is not an index record (a damaged header) is not trusted: the data section is
        // then read to the end of the file, instead of stopping early at that position.
        if me.index_pos != u64::MAX {
            let here = me.file.stream_position().map_err(io)?;
            match me.read_index_connections() {
                Ok(_) => me.index_complete = true,
                Err(0) => {
                    me.index_pos = u64::MAX;
                    me.connections.clear();
                }
                Err(_) => {}
            }
            me.file.seek(SeekFrom::Start(here)).map_err(io)?;
        }
        Ok(me)
    }

    /// Reads the index section's connections; `Err(records read)` when it is damaged
    /// (a record that does not read, or is not a connection or chunk-info record).
    fn read_index_connections(&mut self) -> Result<usize, usize> {
        self.file
            .seek(SeekFrom::Start(self.index_pos))
            .map_err(|_| 0usize)?;
        let mut records = 0;
        loop {
            let Ok(next) = read_record(&mut self.file, self.file_len) else {
                return Err(records);
            };
            let Some((header, data)) = next else {
                return Ok(records);
            };
            let fields = parse_fields(&header).ok_or(records)?;
            match fields.get("op").and_then(|o| o.first()) {
                Some(&OP_CONNECTION) => {
                    let (id, c) = connection_of(&fields, &data).ok_or(records)?;
                    self.connections.insert(id, c);
                }
                Some(&OP_CHUNK_INFO) => {}
                _ => return Err(records),
            }
            records += 1;
        }
    }

    /// Topics and types listed in the index section, when it is intact (a damaged one
    /// may miss topics that the chunks hold).
    pub fn topics(path: &Path) -> Option<Vec<(String, String)>> {
        let s = Self::open(path).ok()?;
        if !s.index_complete || s.connections.is_empty() {
            return None;
        }
        let mut t: Vec<(String, String)> = s
            .connections
            .values()
            .map(|c| (c.topic.to_string(), c.type_name.to_string()))
            .collect();
        t.sort();
        t.dedup();
        Some(t)
    }

    fn container(&self, message: impl Into<String>) -> RecordingError {
        RecordingError::Container {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// Handles records of a chunk's decompressed data.
    fn parse_chunk_records(&mut self, mut data: &[u8]) -> Result<(), RecordingError> {
        while !data.is_empty() {
            let rec = read_record(&mut data, u64::MAX)
                .map_err(|e| self.container(format!("in a chunk: {e}")))?;
            let Some((header, body)) = rec else { break };
            self.handle(&header, body)?;
        }
        Ok(())
    }

    fn handle(&mut self, header: &[u8], data: Vec<u8>) -> Result<(), RecordingError> {
        let fields = parse_fields(header).ok_or_else(|| self.container("bad record header"))?;
        let op = fields.get("op").and_then(|o| o.first()).copied();
        match op {
            Some(OP_CONNECTION) => {
                if let Some((id, c)) = connection_of(&fields, &data) {
                    self.connections.insert(id, c);
                }
            }
            Some(OP_MSG_DATA) => {
                let conn = u32_field(&fields, "conn")
                    .ok_or_else(|| self.container("message without conn"))?;
                let time = u64_field(&fields, "time").unwrap_or(0);
                let log_time_ns = (time & 0xffff_ffff) * 1_000_000_000 + (time >> 32);
                // A message on an unknown connection is unusable; skip it.
                if let Some(c) = self.connections.get(&conn) {
                    self.queue.push_back(RawMessage {
                        topic: c.topic.clone(),
                        type_name: c.type_name.clone(),
                        encoding: Arc::from("ros1"),
                        log_time_ns,
                        data,
                    });
                }
            }
            Some(OP_CHUNK) => {
                let compression = str_field(&fields, "compression").unwrap_or("none");
                let size = u32_field(&fields, "size").unwrap_or(0) as u64;
                if size > MAX_RECORD {
                    return Err(self.container(format!("chunk of {size} bytes")));
                }
                let mut out = Vec::with_capacity(size as usize);
                let res = match compression {
                    "none" => {
                        out = data;
                        Ok(())
                    }
                    "bz2" => bzip2::read::BzDecoder::new(&data[..])
                        .take(size + 1)
                        .read_to_end(&mut out)
                        .map(|_| ()),
                    "lz4" => lz4::Decoder::new(&data[..])
                        .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                        .map(|_| ()),
                    other => {
                        return Err(RecordingError::Unsupported {
                            path: self.path.clone(),
                            what: format!("ROS 1 chunk compression `{other}`"),
                        });
                    }
                };
                if let Err(e) = res {
                    // Keep what decompressed before the fault, then stop.
                    let _ = self.parse_chunk_records(&out);
                    return Err(self.container(format!("{compression} chunk: {e}")));
                }
                self.parse_chunk_records(&out)?;
            }
            _ => {}
        }
        Ok(())
    }
}

impl RawSource for Ros1Source {
    fn next_raw(&mut self) -> Option<Result<RawMessage, RecordingError>> {
        loop {
            if let Some(m) = self.queue.pop_front() {
                return Some(Ok(m));
            }
            if self.failed {
                // Every message before the fault has gone out; then the fault, once.
                return self.pending.take().map(Err);
            }
            let pos = self.file.stream_position().unwrap_or(u64::MAX);
            if pos >= self.index_pos {
                // The index section repeats what the chunks held.
                self.failed = true;
                continue;
            }
            match read_record(&mut self.file, self.file_len) {
                Ok(None) => self.failed = true,
                Err(e) => {
                    self.failed = true;
                    self.pending = Some(self.container(e));
                }
                Ok(Some((header, data))) => {
                    if let Err(e) = self.handle(&header, data) {
                        self.failed = true;
                        self.pending = Some(e);
                    }
                }
            }
        }
    }

    fn wire(&self) -> Wire {
        Wire::Ros1
    }
}
