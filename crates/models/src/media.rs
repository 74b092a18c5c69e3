//! Images to and from the encodings APIs take: base64 PNG or JPEG, data
//! URIs, and frame resizing to what the adapter expects.

use base64::Engine;
use pa_core::{Image, Video};
use serde::{Deserialize, Serialize};

/// How images are sent to a model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageFormat {
    /// Lossless; the default.
    #[default]
    Png,
    /// Smaller uploads (quality 90).
    Jpeg,
}

impl ImageFormat {
    /// The MIME type.
    pub fn mime(self) -> &'static str {
        match self {
            Self::Png => "image/png",
            Self::Jpeg => "image/jpeg",
        }
    }
}

/// An encoded image ready for a request.
#[derive(Clone, Debug)]
pub struct EncodedImage {
    /// The MIME type.
    pub mime: &'static str,
    /// The file bytes.
    pub bytes: Vec<u8>,
}

impl EncodedImage {
    /// Encodes `image` in `format`.
    pub fn encode(image: &Image, format: ImageFormat) -> Result<Self, String> {
        let buffer = image::RgbImage::from_raw(image.width, image.height, image.rgb.clone())
            .ok_or_else(|| {
                format!(
                    "image of {}x{} has the wrong size",
                    image.width, image.height
                )
            })?;
        let mut bytes = Vec::new();
        match format {
            ImageFormat::Png => buffer
                .write_to(
                    &mut std::io::Cursor::new(&mut bytes),
                    image::ImageFormat::Png,
                )
                .map_err(|e| e.to_string())?,
            ImageFormat::Jpeg => image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
                .encode_image(&buffer)
                .map_err(|e| e.to_string())?,
        }
        Ok(Self {
            mime: format.mime(),
            bytes,
        })
    }

    /// Standard base64 of the bytes.
    pub fn base64(&self) -> String {
        base64::engine::general_purpose::STANDARD.encode(&self.bytes)
    }

    /// A `data:` URI.
    pub fn data_uri(&self) -> String {
        format!("data:{};base64,{}", self.mime, self.base64())
    }
}

/// The bytes of a base64 `data:` URI, if `text` is one.
pub fn decode_data_uri(text: &str) -> Option<Vec<u8>> {
    let rest = text.strip_prefix("data:")?;
    let (meta, data) = rest.split_once(',')?;
    if !meta.ends_with(";base64") {
        return None;
    }
    base64::engine::general_purpose::STANDARD
        .decode(data.trim())
        .ok()
}

/// Resizes every frame to `width` x `height` (bilinear), keeping the fps.
pub fn resize_video(video: Video, width: u32, height: u32) -> Video {
    let frames = video
        .frames
        .into_iter()
        .map(|f| {
            if f.width == width && f.height == height {
                return f;
            }
            let Some(buffer) = image::RgbImage::from_raw(f.width, f.height, f.rgb) else {
                return Image::filled(width, height, [0, 0, 0]);
            };
            let scaled = image::imageops::resize(
                &buffer,
                width,
                height,
                image::imageops::FilterType::Triangle,
            );
            Image {
                width,
                height,
                rgb: scaled.into_raw(),
            }
        })
        .collect();
    Video {
        frames,
        fps: video.fps,
    }
}

/// Replaces long base64 strings and data URIs in a request with a short
/// description (size and digest), so a record keeps what was sent without
/// megabytes of pixels.
pub fn summarise_request(value: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::String(s) if (s.starts_with("data:") || s.len() > 128) && looks_like_base64(s) => {
            let bytes = decode_data_uri(s).unwrap_or_else(|| {
                base64::engine::general_purpose::STANDARD
                    .decode(s.trim())
                    .unwrap_or_default()
            });
            Value::String(format!(
                "<{} base64 bytes, sha256 {}>",
                bytes.len(),
                &crate::cache::digest(&[&bytes])[..16]
            ))
        }
        Value::Array(items) => Value::Array(items.iter().map(summarise_request).collect()),
        Value::Object(map) => Value::Object(
            map.iter()
                .map(|(k, v)| (k.clone(), summarise_request(v)))
                .collect(),
        ),
        other => other.clone(),
    }
}

fn looks_like_base64(s: &str) -> bool {
    let body = s.split_once(";base64,").map(|(_, b)| b).unwrap_or(s);
    body.bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"+/=\n\r".contains(&b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips_through_a_data_uri() {
        let mut img = Image::filled(8, 6, [10, 20, 30]);
        img.put_pixel(3, 2, [250, 0, 0]);
        let enc = EncodedImage::encode(&img, ImageFormat::Png).unwrap();
        let bytes = decode_data_uri(&enc.data_uri()).unwrap();
        let back = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (8, 6));
        assert_eq!(back.into_raw(), img.rgb);
        let jpeg = EncodedImage::encode(&img, ImageFormat::Jpeg).unwrap();
        assert_eq!(&jpeg.bytes[..2], &[0xff, 0xd8]);
    }

    #[test]
    fn requests_are_summarised_without_their_pixels() {
        let enc =
            EncodedImage::encode(&Image::filled(64, 64, [1, 2, 3]), ImageFormat::Jpeg).unwrap();
        let req = serde_json::json!({"input": {"image": enc.data_uri(), "prompt": "lift"}});
        let s = summarise_request(&req);
        assert_eq!(s["input"]["prompt"], "lift");
        let img = s["input"]["image"].as_str().unwrap();
        assert!(img.starts_with('<') && img.contains("sha256"), "{img}");
    }

    #[test]
    fn frames_are_resized_and_fps_kept() {
        let v = Video {
            frames: vec![Image::filled(32, 16, [200, 100, 50]); 3],
            fps: 24.0,
        };
        let r = resize_video(v, 8, 8);
        assert_eq!(r.frames.len(), 3);
        assert_eq!((r.frames[0].width, r.frames[0].height), (8, 8));
        assert_eq!(r.frames[0].pixel(4, 4), [200, 100, 50]);
        assert_eq!(r.fps, 24.0);
    }
}
