//! One `recording.mcap` from the parts a restarted recorder leaves: the cut file of each
//! recorder that died (`recording-before-restart*.mcap`, recovered first) and the last
//! recorder's file. Each restarted recorder wrote again, from the tick its predecessor's
//! file ends at, what that file may have lost; so a part's messages of a topic from the
//! first log time of that topic in the next part on are dropped, and the rest are copied
//! in order; a latched topic (transient local, the reference path) keeps its first
//! message only. The result has the profile of the last part (a bag stays a bag).

use std::collections::HashMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use mcap::{Compression, WriteOptions};

/// What a merge did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Merged {
    pub messages: u64,
    /// Messages of a part that the next part holds again.
    pub duplicates: u64,
}

/// Merge `parts` (oldest first) into `out` (which may be one of them): written beside it
/// and renamed over it, so a failure leaves every part as it was.
pub fn merge(parts: &[PathBuf], out: &Path, max_bytes: u64) -> Result<Merged> {
    if parts.is_empty() {
        bail!("nothing to merge");
    }
    let bytes: Vec<Vec<u8>> = parts
        .iter()
        .map(|p| {
            auv_shared::fs_bounded::read_bounded(p, max_bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
        })
        .collect::<Result<_>>()?;
    // Per part, the first log time of each topic.
    let firsts: Vec<HashMap<String, u64>> = bytes
        .iter()
        .map(|b| {
            let mut f = HashMap::new();
            if let Ok(s) = mcap::MessageStream::new(b) {
                for m in s.map_while(|m| m.ok()) {
                    f.entry(m.channel.topic.clone()).or_insert(m.log_time);
                }
            }
            f
        })
        .collect();
    let profile = super::profile_of(bytes.last().expect("a part")).unwrap_or_default();
    let tmp = out.with_extension("mcap.merging");
    let merged = (|| -> Result<Merged> {
        let file = auv_shared::rundir::create_no_follow(&tmp)
            .with_context(|| format!("{}", tmp.display()))?;
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile(profile)
            .library(concat!("auv ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let mut ids = Ids::default();
        let mut sent_once = std::collections::HashSet::new();
        let mut done = Merged {
            messages: 0,
            duplicates: 0,
        };
        for (i, b) in bytes.iter().enumerate() {
            let stream = mcap::MessageStream::new(b)
                .with_context(|| format!("{}: not an MCAP file", parts[i].display()))?;
            let next = firsts.get(i + 1);
            for m in stream.map_while(|m| m.ok()) {
                let again = next
                    .and_then(|n| n.get(&m.channel.topic))
                    .is_some_and(|first| m.log_time >= *first);
                // A latched topic (the reference path) is sent once: each recorder sent
                // it at its start.
                let latched = m
                    .channel
                    .metadata
                    .get("offered_qos_profiles")
                    .is_some_and(|q| q.contains("transient_local"));
                let once_more = latched && !sent_once.insert(m.channel.topic.clone());
                if again || once_more {
                    done.duplicates += 1;
                    continue;
                }
                // The parts number their channels each in its own order: ids are given
                // here, by content.
                let id = ids.of(&mut w, &m.channel)?;
                let header = mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                w.write_to_known_channel(&header, &m.data)?;
                done.messages += 1;
            }
        }
        w.finish()?;
        Ok(done)
    })();
    match merged {
        Ok(m) => {
            std::fs::rename(&tmp, out).with_context(|| format!("{}", out.display()))?;
            Ok(m)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The merged file's schema and channel ids, by content.
#[derive(Default)]
struct Ids {
    schemas: HashMap<(String, String, Vec<u8>), u16>,
    channels: HashMap<(String, u16, String, Vec<(String, String)>), u16>,
}

impl Ids {
    fn of<W: std::io::Write + std::io::Seek>(
        &mut self,
        w: &mut mcap::Writer<W>,
        c: &mcap::Channel,
    ) -> Result<u16> {
        let schema = match &c.schema {
            None => 0,
            Some(s) => {
                let key = (s.name.clone(), s.encoding.clone(), s.data.to_vec());
                match self.schemas.get(&key) {
                    Some(id) => *id,
                    None => {
                        let id = w.add_schema(&s.name, &s.encoding, &s.data)?;
                        self.schemas.insert(key, id);
                        id
                    }
                }
            }
        };
        let meta: Vec<(String, String)> = c
            .metadata
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        let key = (c.topic.clone(), schema, c.message_encoding.clone(), meta);
        if let Some(id) = self.channels.get(&key) {
            return Ok(*id);
        }
        let id = w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?;
        self.channels.insert(key, id);
        Ok(id)
    }
}
