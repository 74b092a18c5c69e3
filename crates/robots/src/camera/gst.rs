//! Cameras GStreamer captures and decodes: V4L2 devices, RTSP and HTTP
//! MJPEG streams and any pipeline a user writes, ending in an `appsink`
//! that hands RGB frames to the driver. A frame's capture time is its
//! buffer's presentation time on the pipeline clock (`base_time` plus its
//! running time), carried over to this machine's clock.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use gstreamer_video as gst_video;

use super::feed::Feed;
use super::Capture;
use crate::dds::now_ns;
use crate::RobotError;

/// Starts `pipeline` (which ends in an appsink named `pa_sink`) and feeds
/// its frames into `feed`; its errors and its end end the feed.
pub fn start(pipeline: &str, feed: Arc<Feed>) -> Result<Capture, RobotError> {
    let err = |what: &str, e: &dyn std::fmt::Display| RobotError::Camera(format!("{what}: {e}"));
    gst::init().map_err(|e| err("GStreamer did not start", &e))?;
    let element = gst::parse::launch(pipeline).map_err(|e| err("the pipeline", &e))?;
    let pipeline = element
        .downcast::<gst::Pipeline>()
        .map_err(|_| RobotError::Camera("the pipeline is not a pipeline".into()))?;
    let sink = pipeline
        .by_name("pa_sink")
        .and_then(|e| e.downcast::<gst_app::AppSink>().ok())
        .ok_or_else(|| RobotError::Camera("the pipeline has no appsink pa_sink".into()))?;
    let frames = feed.clone();
    sink.set_callbacks(
        gst_app::AppSinkCallbacks::builder()
            .new_sample(move |sink| {
                let sample = sink.pull_sample().map_err(|_| gst::FlowError::Eos)?;
                match frame(sink, &sample) {
                    Ok((image, captured)) => frames.push(image, captured),
                    Err(why) => {
                        frames.end(why);
                        return Err(gst::FlowError::Error);
                    }
                }
                Ok(gst::FlowSuccess::Ok)
            })
            .build(),
    );
    let bus = pipeline
        .bus()
        .ok_or_else(|| RobotError::Camera("the pipeline has no bus".into()))?;
    if let Err(e) = pipeline.set_state(gst::State::Playing) {
        let why = bus_error(&bus).unwrap_or_else(|| e.to_string());
        let _ = pipeline.set_state(gst::State::Null);
        return Err(RobotError::Camera(why));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let watch = std::thread::Builder::new()
        .name("camera bus".into())
        .spawn(move || {
            while !stop2.load(Ordering::Relaxed) {
                let Some(msg) = bus.timed_pop_filtered(
                    gst::ClockTime::from_mseconds(50),
                    &[gst::MessageType::Error, gst::MessageType::Eos],
                ) else {
                    continue;
                };
                match msg.view() {
                    gst::MessageView::Error(e) => feed.end(describe_error(e)),
                    _ => feed.end("the stream ended".into()),
                }
                return;
            }
        })?;
    Ok(Capture::new(move || {
        stop.store(true, Ordering::Relaxed);
        let _ = watch.join();
        let _ = pipeline.set_state(gst::State::Null);
    }))
}

/// An error and GStreamer's detail of it, on one line.
fn describe_error(e: &gst::message::Error) -> String {
    let text = match e.debug() {
        Some(d) => format!("{} ({d})", e.error()),
        None => e.error().to_string(),
    };
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The first error already on the bus, if any.
fn bus_error(bus: &gst::Bus) -> Option<String> {
    let msg = bus.timed_pop_filtered(
        gst::ClockTime::from_mseconds(500),
        &[gst::MessageType::Error],
    )?;
    match msg.view() {
        gst::MessageView::Error(e) => Some(describe_error(e)),
        _ => None,
    }
}

/// A sample's RGB image and its capture time (ns since the Unix epoch).
fn frame(
    sink: &gst_app::AppSink,
    sample: &gst::Sample,
) -> Result<(pa_core::Image, Option<i64>), String> {
    let buffer = sample.buffer().ok_or("a sample without a buffer")?;
    let caps = sample.caps().ok_or("a sample without caps")?;
    let info = gst_video::VideoInfo::from_caps(caps).map_err(|e| e.to_string())?;
    let (w, h) = (info.width() as usize, info.height() as usize);
    let stride = info.stride()[0] as usize;
    let map = buffer.map_readable().map_err(|e| e.to_string())?;
    if w == 0 || h == 0 || stride < w * 3 || map.len() < stride * (h - 1) + w * 3 {
        return Err(format!("a {w} x {h} frame in {} bytes", map.len()));
    }
    let mut rgb = Vec::with_capacity(w * h * 3);
    for row in map.chunks(stride).take(h) {
        rgb.extend_from_slice(&row[..w * 3]);
    }
    let image = pa_core::Image {
        width: w as u32,
        height: h as u32,
        rgb,
    };
    Ok((image, capture_time(sink, sample, buffer)))
}

/// When the buffer was captured, on this machine's clock: its running
/// time plus the pipeline's base time is a time on the pipeline clock;
/// how long ago that was, by the same clock, is taken off now.
fn capture_time(
    sink: &gst_app::AppSink,
    sample: &gst::Sample,
    buffer: &gst::BufferRef,
) -> Option<i64> {
    let pts = buffer.pts()?;
    let segment = sample.segment()?.downcast_ref::<gst::ClockTime>()?;
    let running = segment.to_running_time(pts)?;
    let clock = sink.clock()?;
    let base = sink.base_time()?;
    let age_ns = clock.time().nseconds() as i64 - (base + running).nseconds() as i64;
    (age_ns >= 0).then(|| now_ns() - age_ns)
}
