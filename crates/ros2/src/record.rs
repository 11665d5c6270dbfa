//! `--record FILE.mcap`: every message a node publishes or takes, in ROS 2 CDR with its
//! message schema (`ros2msg`), in the MCAP format `ros2 bag` and Foxglove read.
//!
//! The file is written under a temporary name beside the target and renamed when the node
//! stops, so an interrupted run never leaves a half-written recording under the given name.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created or written.
    #[error("{path}: {message}")]
    Io {
        /// The recording.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// An open recording.
pub struct Recorder {
    path: PathBuf,
    tmp: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    sequence: u32,
    counts: BTreeMap<String, u64>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish()
    }
}

impl Recorder {
    /// Starts a recording at `path` (written as `path.partial`, renamed by [`finish`](Self::finish)).
    pub fn create(path: &Path) -> Result<Recorder, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".partial");
        let tmp = PathBuf::from(tmp);
        let file = File::create(&tmp).map_err(|e| io(&e))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(BufWriter::new(file))
            .map_err(|e| io(&e))?;
        Ok(Recorder {
            path: path.to_path_buf(),
            tmp,
            writer,
            channels: HashMap::new(),
            sequence: 0,
            counts: BTreeMap::new(),
        })
    }

    /// Records one message of `topic` (`/drone_0/pose`), type `pkg/msg/Name` with `schema`,
    /// `cdr` the serialized payload (little-endian, without the encapsulation header).
    /// `offered_qos` gives the topic's `offered_qos_profiles` (rosbag2's YAML) when its channel
    /// is first written.
    pub fn record(
        &mut self,
        topic: &str,
        type_name: &str,
        schema: &str,
        offered_qos: &dyn Fn() -> String,
        cdr: &[u8],
        time_ns: u64,
    ) -> Result<(), RecordError> {
        let path = self.path.clone();
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: path.clone(),
            message: e.to_string(),
        };
        let channel = match self.channels.get(topic) {
            Some(c) => *c,
            None => {
                let s = self
                    .writer
                    .add_schema(type_name, "ros2msg", schema.as_bytes())
                    .map_err(|e| io(&e))?;
                // The two keys Jazzy's rosbag2 writes on a channel; `ros2 bag play` takes the
                // publisher's reliability and durability from the first.
                let metadata = BTreeMap::from([
                    ("offered_qos_profiles".to_string(), offered_qos()),
                    ("topic_type_hash".to_string(), String::new()),
                ]);
                let c = self
                    .writer
                    .add_channel(s, topic, "cdr", &metadata)
                    .map_err(|e| io(&e))?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let mut data = Vec::with_capacity(cdr.len() + 4);
        data.extend_from_slice(&[0, 1, 0, 0]);
        data.extend_from_slice(cdr);
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time: time_ns,
                    publish_time: time_ns,
                },
                &data,
            )
            .map_err(|e| io(&e))?;
        *self.counts.entry(topic.to_string()).or_default() += 1;
        Ok(())
    }

    /// Messages recorded so far, per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Writes the summary and moves the file into place; the counts per topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: self.path.clone(),
            message: e.to_string(),
        };
        self.writer.finish().map_err(|e| io(&e))?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| io(&e))?;
        Ok(std::mem::take(&mut self.counts))
    }
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Message, StringMsg};

    #[test]
    fn a_recording_appears_only_when_finished_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let m = StringMsg { data: "hi".into() };
        let cdr = crate::raw::to_cdr(&m).unwrap();
        r.record(
            "/swarm/status",
            &StringMsg::full_name(),
            &StringMsg::schema(),
            &|| crate::qos::offered_qos_yaml(&[crate::qos::Offered::of(&crate::qos::map())]),
            &cdr,
            5,
        )
        .unwrap();
        assert!(!path.exists());
        let counts = r.finish().unwrap();
        assert_eq!(counts["/swarm/status"], 1);
        let bytes = std::fs::read(&path).unwrap();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(msgs.len(), 1);
        assert_eq!(msgs[0].channel.topic, "/swarm/status");
        assert_eq!(msgs[0].channel.message_encoding, "cdr");
        let schema = msgs[0].channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, "std_msgs/msg/String");
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(&msgs[0].data[..4], &[0, 1, 0, 0]);
        assert_eq!(&msgs[0].data[4..], &cdr[..]);
        let qos = &msgs[0].channel.metadata["offered_qos_profiles"];
        assert!(qos.starts_with("- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local\n"), "{qos}");
    }
}
