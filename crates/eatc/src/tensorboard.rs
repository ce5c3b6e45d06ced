//! A TensorBoard event file writer: scalars only, no dependencies.
//!
//! The file is a TFRecord stream (each record: `u64` length, masked CRC-32C
//! of the length, the data, masked CRC-32C of the data, all little-endian)
//! of `tensorflow.Event` protocol buffers. The first event carries
//! `file_version = "brain.Event:2"`; each later one a `Summary` with
//! `simple_value` scalars at an integer step. Only the handful of protobuf
//! fields needed are encoded, by hand:
//!
//! | message | field | number, wire type |
//! |---|---|---|
//! | `Event` | `wall_time` (double) | 1, 64-bit |
//! | `Event` | `step` (int64) | 2, varint |
//! | `Event` | `file_version` (string) | 3, length-delimited |
//! | `Event` | `summary` (Summary) | 5, length-delimited |
//! | `Summary` | `value` (repeated Value) | 1, length-delimited |
//! | `Summary.Value` | `tag` (string) | 1, length-delimited |
//! | `Summary.Value` | `simple_value` (float) | 2, 32-bit |

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78) lookup table.
const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0x82F6_3B78 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32C of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c = CRC_TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// TFRecord's masked CRC: rotate right by 15 and add a constant.
pub fn masked_crc(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, ((field as u64) << 3) | wire as u64);
}

fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    key(out, field, 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// Encode an `Event` with `wall_time`, `step` and either a file version or
/// scalar values.
fn event(
    wall_time: f64,
    step: i64,
    file_version: Option<&str>,
    scalars: &[(&str, f32)],
) -> Vec<u8> {
    let mut e = Vec::new();
    key(&mut e, 1, 1);
    e.extend_from_slice(&wall_time.to_le_bytes());
    key(&mut e, 2, 0);
    varint(&mut e, step as u64);
    if let Some(v) = file_version {
        bytes_field(&mut e, 3, v.as_bytes());
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, v) in scalars {
            let mut value = Vec::new();
            bytes_field(&mut value, 1, tag.as_bytes());
            key(&mut value, 2, 5);
            value.extend_from_slice(&v.to_le_bytes());
            bytes_field(&mut summary, 1, &value);
        }
        bytes_field(&mut e, 5, &summary);
    }
    e
}

/// Frame `data` as one TFRecord.
fn record(out: &mut impl Write, data: &[u8]) -> std::io::Result<()> {
    let len = (data.len() as u64).to_le_bytes();
    out.write_all(&len)?;
    out.write_all(&masked_crc(&len).to_le_bytes())?;
    out.write_all(data)?;
    out.write_all(&masked_crc(data).to_le_bytes())
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// An open event file in a run folder.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

/// How the names of eatc's event files begin (a run folder may hold several:
/// one per process that trained into it).
pub const FILE_PREFIX: &str = "events.out.tfevents.";

impl EventWriter {
    /// Create `events.out.tfevents.<seconds>.eatc.<pid>` in `dir` (a fresh
    /// file per process, as TensorBoard expects; it reads all of them).
    pub fn create(dir: &Path) -> Result<Self> {
        let t = now();
        let path = dir.join(format!(
            "{FILE_PREFIX}{}.eatc.{}",
            t as u64,
            std::process::id()
        ));
        let file = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = EventWriter {
            path,
            out: BufWriter::new(file),
        };
        let first = event(t, 0, Some("brain.Event:2"), &[]);
        record(&mut w.out, &first).with_context(|| format!("writing {}", w.path.display()))?;
        w.flush()?;
        Ok(w)
    }

    /// Write scalars (non-finite values are skipped) at `step` and flush.
    pub fn scalars(&mut self, step: u64, values: &[(&str, f32)]) -> Result<()> {
        let finite: Vec<(&str, f32)> = values
            .iter()
            .copied()
            .filter(|(_, v)| v.is_finite())
            .collect();
        if finite.is_empty() {
            return Ok(());
        }
        let e = event(now(), step as i64, None, &finite);
        record(&mut self.out, &e).with_context(|| format!("writing {}", self.path.display()))?;
        self.flush()
    }

    fn flush(&mut self) -> Result<()> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        // the CRC-32C check value of "123456789" (RFC 3720 / iSCSI)
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn records_frame_their_data_with_checksums() {
        let mut buf = Vec::new();
        record(&mut buf, b"abc").unwrap();
        assert_eq!(buf.len(), 8 + 4 + 3 + 4);
        assert_eq!(u64::from_le_bytes(buf[0..8].try_into().unwrap()), 3);
        assert_eq!(
            u32::from_le_bytes(buf[8..12].try_into().unwrap()),
            masked_crc(&buf[0..8])
        );
        assert_eq!(&buf[12..15], b"abc");
        assert_eq!(
            u32::from_le_bytes(buf[15..19].try_into().unwrap()),
            masked_crc(b"abc")
        );
    }

    #[test]
    fn scalar_event_encodes_tag_step_and_value() {
        let e = event(1.5, 300, None, &[("charts/x", 0.25)]);
        // wall_time: key 0x09 then the double
        assert_eq!(e[0], 0x09);
        assert_eq!(f64::from_le_bytes(e[1..9].try_into().unwrap()), 1.5);
        // step: key 0x10, varint 300 = 0xac 0x02
        assert_eq!(&e[9..12], &[0x10, 0xac, 0x02]);
        // summary (field 5, wire 2) holding one value with the tag and the float
        assert_eq!(e[12], 0x2a);
        let tail = &e[e.len() - 5..];
        assert_eq!(tail[0], 0x15); // simple_value: field 2, 32-bit
        assert_eq!(f32::from_le_bytes(tail[1..5].try_into().unwrap()), 0.25);
        assert!(e.windows(8).any(|w| w == b"charts/x"));
    }
}
