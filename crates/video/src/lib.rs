//! H.264 MP4 files for PhysicalAgent's videos: written for every imagined
//! video of a run (playable by common players and browsers) and read back
//! for tools that work from files.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;

use mp4::{
    AvcConfig, FourCC, MediaConfig, Mp4Config, Mp4Reader, Mp4Sample, Mp4Writer, TrackConfig,
    TrackType,
};
use openh264::decoder::Decoder;
use openh264::encoder::{BitRate, Encoder, EncoderConfig, FrameRate, FrameType, RateControlMode};
use openh264::formats::{RgbSliceU8, YUVBuffer, YUVSource};
use openh264::OpenH264API;
use pa_core::{Image, Video};

pub mod overlay;

/// Why a video could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// The frames cannot be encoded as they are.
    #[error("{0}")]
    Invalid(String),
    /// The H.264 codec failed.
    #[error("h.264: {0}")]
    Codec(String),
    /// The MP4 container failed.
    #[error("mp4: {0}")]
    Container(String),
    /// File access.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

/// MP4 time units per second.
const TIMESCALE: u32 = 90_000;

/// Splits an Annex B stream into NAL units without their start codes.
fn nal_units(stream: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= stream.len() {
        if stream[i] == 0 && stream[i + 1] == 0 && stream[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    starts
        .iter()
        .enumerate()
        .map(|(k, &s)| {
            let mut end = starts.get(k + 1).map_or(stream.len(), |n| n - 3);
            while end > s && stream[end - 1] == 0 {
                end -= 1;
            }
            &stream[s..end]
        })
        .filter(|n| !n.is_empty())
        .collect()
}

/// Writes `video` to `path` as an H.264 MP4 (frame sizes must be even).
pub fn write_mp4(video: &Video, path: &Path) -> Result<(), VideoError> {
    let first = video
        .frames
        .first()
        .ok_or_else(|| VideoError::Invalid("a video needs at least one frame".into()))?;
    let (w, h) = (first.width as usize, first.height as usize);
    if w % 2 != 0 || h % 2 != 0 || w == 0 || h == 0 {
        return Err(VideoError::Invalid(format!(
            "frame size {w}x{h} must be even"
        )));
    }
    if video
        .frames
        .iter()
        .any(|f| f.width as usize != w || f.height as usize != h)
    {
        return Err(VideoError::Invalid("frames differ in size".into()));
    }
    if video.fps.is_nan() || video.fps <= 0.0 {
        return Err(VideoError::Invalid("frame rate must be positive".into()));
    }
    let config = EncoderConfig::new()
        .bitrate(BitRate::from_bps(2_000_000))
        .max_frame_rate(FrameRate::from_hz(video.fps as f32))
        .rate_control_mode(RateControlMode::Off)
        .skip_frames(false);
    let mut encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
        .map_err(|e| VideoError::Codec(e.to_string()))?;
    let mut samples = Vec::with_capacity(video.frames.len());
    let (mut sps, mut pps) = (None, None);
    for frame in &video.frames {
        let yuv = YUVBuffer::from_rgb_source(RgbSliceU8::new(&frame.rgb, (w, h)));
        let bits = encoder
            .encode(&yuv)
            .map_err(|e| VideoError::Codec(e.to_string()))?;
        let is_sync = matches!(bits.frame_type(), FrameType::IDR | FrameType::I);
        let stream = bits.to_vec();
        let mut avcc = Vec::with_capacity(stream.len());
        for nal in nal_units(&stream) {
            match nal[0] & 0x1f {
                7 => sps = Some(nal.to_vec()),
                8 => pps = Some(nal.to_vec()),
                _ => {
                    avcc.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                    avcc.extend_from_slice(nal);
                }
            }
        }
        samples.push((avcc, is_sync));
    }
    let (sps, pps) = match (sps, pps) {
        (Some(s), Some(p)) => (s, p),
        _ => return Err(VideoError::Codec("the encoder produced no SPS/PPS".into())),
    };
    let file = BufWriter::new(File::create(path)?);
    let container = |e: mp4::Error| VideoError::Container(e.to_string());
    let mut writer = Mp4Writer::write_start(
        file,
        &Mp4Config {
            major_brand: FourCC::from(*b"isom"),
            minor_version: 512,
            compatible_brands: [*b"isom", *b"iso2", *b"avc1", *b"mp41"]
                .into_iter()
                .map(FourCC::from)
                .collect(),
            timescale: 1000,
        },
    )
    .map_err(container)?;
    writer
        .add_track(&TrackConfig {
            track_type: TrackType::Video,
            timescale: TIMESCALE,
            language: "und".into(),
            media_conf: MediaConfig::AvcConfig(AvcConfig {
                width: w as u16,
                height: h as u16,
                seq_param_set: sps,
                pic_param_set: pps,
            }),
        })
        .map_err(container)?;
    let frame_ticks = (TIMESCALE as f64 / video.fps).round() as u32;
    for (k, (bytes, is_sync)) in samples.into_iter().enumerate() {
        writer
            .write_sample(
                1,
                &Mp4Sample {
                    start_time: k as u64 * frame_ticks as u64,
                    duration: frame_ticks,
                    rendering_offset: 0,
                    is_sync,
                    bytes: bytes::Bytes::from(bytes),
                },
            )
            .map_err(container)?;
    }
    writer.write_end().map_err(container)?;
    Ok(())
}

/// Reads the first video track of an H.264 MP4 file back into frames.
pub fn read_mp4(path: &Path) -> Result<Video, VideoError> {
    let size = std::fs::metadata(path)?.len();
    decode_from(BufReader::new(File::open(path)?), size)
}

/// Decodes an H.264 MP4 held in memory (a downloaded video) into frames.
pub fn decode_mp4(bytes: &[u8]) -> Result<Video, VideoError> {
    decode_from(std::io::Cursor::new(bytes), bytes.len() as u64)
}

fn decode_from<R: std::io::Read + std::io::Seek>(input: R, size: u64) -> Result<Video, VideoError> {
    let container = |e: mp4::Error| VideoError::Container(e.to_string());
    let mut reader = Mp4Reader::read_header(input, size).map_err(container)?;
    let (track_id, sps, pps, fps) = {
        let track = reader
            .tracks()
            .values()
            .find(|t| t.track_type().ok() == Some(TrackType::Video))
            .ok_or_else(|| VideoError::Container("no video track".into()))?;
        (
            track.track_id(),
            track.sequence_parameter_set().map_err(container)?.to_vec(),
            track.picture_parameter_set().map_err(container)?.to_vec(),
            track.frame_rate(),
        )
    };
    let mut decoder = Decoder::with_api_config(OpenH264API::from_source(), Default::default())
        .map_err(|e| VideoError::Codec(e.to_string()))?;
    let mut frames = Vec::new();
    let count = reader.sample_count(track_id).map_err(container)?;
    let start_code = [0u8, 0, 0, 1];
    for id in 1..=count {
        let Some(sample) = reader.read_sample(track_id, id).map_err(container)? else {
            continue;
        };
        let mut annex_b = Vec::new();
        if id == 1 {
            for ps in [&sps, &pps] {
                annex_b.extend_from_slice(&start_code);
                annex_b.extend_from_slice(ps);
            }
        }
        let mut rest: &[u8] = &sample.bytes;
        while rest.len() >= 4 {
            let n = u32::from_be_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
            if rest.len() < 4 + n {
                return Err(VideoError::Container(format!("sample {id} is truncated")));
            }
            annex_b.extend_from_slice(&start_code);
            annex_b.extend_from_slice(&rest[4..4 + n]);
            rest = &rest[4 + n..];
        }
        if let Some(yuv) = decoder
            .decode(&annex_b)
            .map_err(|e| VideoError::Codec(e.to_string()))?
        {
            let (w, h) = yuv.dimensions();
            let mut rgb = vec![0; w * h * 3];
            yuv.write_rgb8(&mut rgb);
            frames.push(Image {
                width: w as u32,
                height: h as u32,
                rgb,
            });
        }
    }
    Ok(Video {
        frames,
        fps: if fps > 0.0 { fps } else { 16.0 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving_square(frames: usize) -> Video {
        let frames = (0..frames)
            .map(|k| {
                let mut img = Image::filled(64, 48, [30, 30, 60]);
                for y in 10..26 {
                    for x in 0..16 {
                        img.put_pixel((x + 2 * k) as i64, y, [250, 200, 40]);
                    }
                }
                img
            })
            .collect();
        Video { frames, fps: 16.0 }
    }

    #[test]
    fn round_trips_through_an_h264_mp4() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.mp4");
        let video = moving_square(20);
        write_mp4(&video, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[4..8], b"ftyp");
        let back = read_mp4(&path).unwrap();
        assert_eq!(back.frames.len(), 20);
        assert!((back.fps - 16.0).abs() < 0.01, "{}", back.fps);
        // Lossy, but close: mean absolute error per channel under 6 levels.
        for (a, b) in video.frames.iter().zip(&back.frames) {
            let err: u64 = a
                .rgb
                .iter()
                .zip(&b.rgb)
                .map(|(x, y)| x.abs_diff(*y) as u64)
                .sum();
            assert!((err as f64 / a.rgb.len() as f64) < 6.0);
        }
    }

    #[test]
    fn refuses_odd_sizes_and_empty_videos() {
        let dir = tempfile::tempdir().unwrap();
        let odd = Video {
            frames: vec![Image::filled(5, 4, [0, 0, 0])],
            fps: 16.0,
        };
        assert!(write_mp4(&odd, &dir.path().join("a.mp4")).is_err());
        let empty = Video {
            frames: vec![],
            fps: 16.0,
        };
        assert!(write_mp4(&empty, &dir.path().join("b.mp4")).is_err());
        assert!(read_mp4(&dir.path().join("missing.mp4")).is_err());
    }

    #[test]
    fn decodes_from_memory_and_refuses_truncated_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.mp4");
        write_mp4(&moving_square(6), &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(decode_mp4(&bytes).unwrap().frames.len(), 6);
        assert!(decode_mp4(&bytes[..bytes.len() / 2]).is_err());
        assert!(decode_mp4(b"<html>not a video</html>").is_err());
    }
}
