#!/usr/bin/python3
"""A network camera stand-in built on GStreamer, for the camera client's
tests: a real RTSP server (gst-rtsp-server) or an MJPEG-over-HTTP server whose
frames come from a GStreamer pipeline. It shares no code with the client.

Run it with Debian's Python (`/usr/bin/python3`: python3-gi, GStreamer 1.22,
gir1.2-gst-rtsp-server-1.0, gstreamer1.0-plugins-base and -good):

    gst_camera_server.py (--rtsp | --mjpeg) [--width 320] [--height 240]
                         [--fps 15] [--pattern smpte] [--port 0]

--port 0 picks a free port; it always listens on 127.0.0.1 only. Once it
listens it prints exactly one line on standard output (flushed):

    url rtsp://127.0.0.1:PORT/cam           (--rtsp)
    url http://127.0.0.1:PORT/cam.mjpg      (--mjpeg)

Then it reads control lines on standard input, one per line, and answers
each on standard output once it has been carried out:

    pause    -> "ok pause"   every connection stays open, no more frames are
                             sent (a stalled camera)
    resume   -> "ok resume"  frames flow again
    stop     -> "ok stop"    the camera goes away, as when it is unplugged or
                             its server dies: every client connection is
                             closed, RTSP sessions are torn down, the
                             listening socket is closed (new connections are
                             refused); the process stays until quit / EOF
    quit     -> "ok quit"    exits 0 (so does end of file on stdin, silently)
    other    -> "error unknown command: LINE"

SIGTERM and SIGINT make it exit 0 at once. Nothing else goes to standard
output; diagnostics go to standard error.

Sources, each fact from public material:

* GStreamer element reference (gstreamer.freedesktop.org/documentation):
  videotestsrc `is-live` (timestamps from the running clock, one buffer per
  frame period) and `pattern` (nicks: smpte, snow, black, white, red, green,
  blue, checkers-1, ..., ball, smpte75, smpte100, bar, ...); jpegenc (Motion
  JPEG frames, default quality 85); rtpjpegpay (RFC 2435 JPEG over RTP,
  static payload type 26, frame sizes a multiple of 8 up to 2040, baseline
  4:2:0 / 4:2:2 JPEG, hence `format=I420` before jpegenc); valve (`drop`
  TRUE drops buffers; sticky events are pushed again when it opens);
  appsink (`try-pull-sample` action signal, `max-buffers`, `drop`);
  multipartdemux / souphttpsrc for the clients used in its own checks.
* gst-rtsp-server API (GstRtspServer 1.0): RTSPServer.set_address /
  set_service ("0" binds a free port), attach() returns the GLib source id of
  the listening socket, get_bound_port(); RTSPMountPoints.add_factory /
  remove_factory; RTSPMediaFactory.set_launch with payloaders named pay0,
  pay1, ... (one RTSP stream each), set_shared(True) (one media for all
  clients), the `media-configure` signal (the media's pipeline, before it is
  prepared); default transports UDP, UDP multicast and TCP interleaved
  (RTSPMediaFactory `protocols` default); RTSPServer.client_filter and
  RTSPSessionPool.filter with FilterResult.REMOVE (close a client's
  connection / remove a session); RTSPMedia.unprepare. Its
  test-launch example launches `( videotestsrc ! ... ! rtpjpegpay name=pay0
  pt=26 )`.
* RTSP 1.0, RFC 2326: DESCRIBE / SETUP / PLAY / TEARDOWN; transports
  RTP/AVP (UDP) and RTP/AVP/TCP;interleaved.
* multipart/x-mixed-replace: RFC 2046 section 5.1.1 (boundary parameter,
  each part preceded by CRLF "--" boundary, headers, blank line, body) and the
  way network cameras and GStreamer's multipartmux write MJPEG streams: per
  part `Content-Type: image/jpeg` and `Content-Length: N`.

Choices where the sources are silent:

* RTSP: the mount is /cam, the media is shared; `pause` closes a valve in
  front of the payloader (`videotestsrc ! capsfilter ! jpegenc ! valve !
  rtpjpegpay`): no RTP packets for the stream, while the RTSP connection, the
  session and RTCP stay up. A client that opens a new media while paused (no
  client connected) waits for the first frame, i.e. until `resume`.
* MJPEG: the path is /cam.mjpg (anything else: 404), boundary `frame`, HTTP
  1.0 with `Connection: close`; each client gets the frames produced after it
  connected, each part `--frame\\r\\nContent-Type: image/jpeg\\r\\n
  Content-Length: N\\r\\n\\r\\n<JPEG>\\r\\n`. `pause` keeps the connections but
  writes nothing.
* The picture is the plain videotestsrc pattern, nothing burned in (smpte:
  seven vertical bars across the top two thirds, white, yellow, cyan, green,
  magenta, red, blue from left to right, each 1/7 of the width).
"""

import argparse
import signal
import socket
import sys
import threading

import gi

gi.require_version("Gst", "1.0")
from gi.repository import GLib, Gst  # noqa: E402

_out_lock = threading.Lock()


def say(line):
    """One line on standard output, flushed; quiet if the reader is gone."""
    with _out_lock:
        try:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass


def log(msg):
    try:
        print(f"gst_camera_server: {msg}", file=sys.stderr, flush=True)
    except (BrokenPipeError, OSError, ValueError):
        pass


def raw_caps(a, rtp):
    fmt = "format=I420," if rtp else ""
    return f"video/x-raw,{fmt}width={a.width},height={a.height},framerate={a.fps}/1"


def read_commands(dispatch):
    """Reads control lines on a thread; end of file counts as quit."""

    def run():
        try:
            for line in sys.stdin:
                cmd = line.strip()
                if cmd:
                    dispatch(cmd, True)
                    if cmd == "quit":
                        return
        except (OSError, ValueError):
            pass
        dispatch("quit", False)

    threading.Thread(target=run, name="stdin", daemon=True).start()


# --------------------------------------------------------------------- RTSP


class RtspCamera:
    def __init__(self, a):
        gi.require_version("GstRtspServer", "1.0")
        from gi.repository import GstRtspServer

        self.S = GstRtspServer
        self.paused = False
        self.stopped = False
        self.valves = {}  # media -> valve
        self.loop = GLib.MainLoop()

        self.server = GstRtspServer.RTSPServer()
        self.server.set_address("127.0.0.1")
        self.server.set_service(str(a.port))
        self.factory = GstRtspServer.RTSPMediaFactory()
        self.factory.set_launch(
            f"( videotestsrc is-live=true pattern={a.pattern} ! {raw_caps(a, True)} ! jpegenc ! "
            f"valve name=stall drop=false ! rtpjpegpay name=pay0 pt=26 )"
        )
        self.factory.set_shared(True)
        self.factory.connect("media-configure", self.on_media_configure)
        self.mounts = self.server.get_mount_points()
        self.mounts.add_factory("/cam", self.factory)
        self.source_id = self.server.attach(None)
        if not self.source_id:
            raise SystemExit("gst_camera_server: could not listen")
        self.port = self.server.get_bound_port()

    def on_media_configure(self, _factory, media):
        valve = media.get_element().get_by_name("stall")
        valve.set_property("drop", self.paused)
        self.valves[media] = valve
        media.connect("unprepared", self.on_media_unprepared)

    def on_media_unprepared(self, media):
        self.valves.pop(media, None)

    def set_paused(self, paused):
        self.paused = paused
        for valve in self.valves.values():
            valve.set_property("drop", paused)

    def stop(self):
        if self.stopped:
            return
        self.stopped = True
        # No new connections, nothing mounted.
        if self.source_id:
            GLib.source_remove(self.source_id)
            self.source_id = 0
        self.mounts.remove_factory("/cam")
        R = self.S.RTSPFilterResult.REMOVE
        # Sessions first (their UDP streams go with them), then connections.
        self.server.get_session_pool().filter(lambda *_: R, None)
        self.server.client_filter(lambda *_: R, None)
        for media in list(self.valves):
            media.unprepare()
        self.valves.clear()

    def command(self, cmd, ack):
        def run():
            try:
                if cmd == "pause":
                    self.set_paused(True)
                elif cmd == "resume":
                    self.set_paused(False)
                elif cmd == "stop":
                    self.stop()
                elif cmd == "quit":
                    self.stop()
                else:
                    say(f"error unknown command: {cmd}")
                    return False
            except Exception as e:  # noqa: BLE001 - report, keep serving
                log(f"{cmd}: {e!r}")
                say(f"error {cmd}: {e}")
            else:
                if ack:
                    say(f"ok {cmd}")
            if cmd == "quit":
                self.loop.quit()
            return False

        GLib.idle_add(run)

    def run(self):
        def on_signal():
            self.loop.quit()
            return False

        GLib.unix_signal_add(GLib.PRIORITY_DEFAULT, signal.SIGTERM, on_signal)
        GLib.unix_signal_add(GLib.PRIORITY_DEFAULT, signal.SIGINT, on_signal)
        say(f"url rtsp://127.0.0.1:{self.port}/cam")
        read_commands(self.command)
        self.loop.run()


# -------------------------------------------------------------------- MJPEG

BOUNDARY = "frame"


class MjpegCamera:
    def __init__(self, a):
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        self.a = a
        self.cond = threading.Condition()
        self.frame = None
        self.seq = 0
        self.paused = False
        self.stopped = False
        self.done = threading.Event()
        self.clients = set()

        self.pipeline = Gst.parse_launch(
            f"videotestsrc is-live=true pattern={a.pattern} ! {raw_caps(a, False)} ! jpegenc ! "
            f"appsink name=sink max-buffers=2 drop=true sync=false"
        )
        self.sink = self.pipeline.get_by_name("sink")

        camera = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.0"
            server_version = "gst_camera_server"

            def log_message(self, *_):
                pass

            def do_GET(self):
                if self.path.split("?", 1)[0] != "/cam.mjpg":
                    try:
                        self.send_error(404)
                    except OSError:
                        pass
                    return
                camera.stream(self)

        class Server(ThreadingHTTPServer):
            daemon_threads = True
            allow_reuse_address = True

            def handle_error(self, request, client_address):
                log(f"client {client_address}: {sys.exc_info()[1]!r}")

        try:
            self.httpd = Server(("127.0.0.1", a.port), Handler)
        except OSError as e:
            raise SystemExit(f"gst_camera_server: could not listen on 127.0.0.1:{a.port}: {e}")
        self.port = self.httpd.server_address[1]

    # Frames: one thread pulls JPEGs from the appsink and hands each to the
    # client threads.
    def produce(self):
        bus = self.pipeline.get_bus()
        while not self.done.is_set():
            msg = bus.pop_filtered(Gst.MessageType.ERROR | Gst.MessageType.EOS)
            if msg is not None:
                if msg.type == Gst.MessageType.ERROR:
                    err, dbg = msg.parse_error()
                    log(f"pipeline error: {err.message} ({dbg})")
                self.done.set()
                return
            sample = self.sink.emit("try-pull-sample", 100 * Gst.MSECOND)
            if sample is None:
                continue
            buf = sample.get_buffer()
            ok, info = buf.map(Gst.MapFlags.READ)
            if not ok:
                continue
            try:
                data = bytes(info.data)
            finally:
                buf.unmap(info)
            with self.cond:
                if self.paused or self.stopped:
                    continue
                self.frame = data
                self.seq += 1
                self.cond.notify_all()

    def next_frame(self, seen):
        """The first frame after `seen`, or None once stopped."""
        with self.cond:
            while not self.stopped and self.seq == seen:
                self.cond.wait(0.5)
            if self.stopped:
                return None, seen
            return self.frame, self.seq

    def stream(self, h):
        with self.cond:
            if self.stopped:
                return
            self.clients.add(h.connection)
            seen = self.seq
        try:
            h.send_response(200)
            h.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            h.send_header("Cache-Control", "no-cache, no-store, must-revalidate")
            h.send_header("Pragma", "no-cache")
            h.send_header("Connection", "close")
            h.end_headers()
            h.wfile.flush()
            while True:
                frame, seen = self.next_frame(seen)
                if frame is None:
                    break
                head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(frame)}\r\n\r\n"
                h.wfile.write(head.encode("ascii") + frame + b"\r\n")
                h.wfile.flush()
        except (OSError, ValueError):
            pass  # the client went away, or stop closed its socket
        finally:
            with self.cond:
                self.clients.discard(h.connection)
            h.close_connection = True

    def stop(self):
        with self.cond:
            if self.stopped:
                return
            self.stopped = True
            clients = list(self.clients)
            self.cond.notify_all()
        self.httpd.shutdown()
        self.httpd.server_close()
        for c in clients:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.pipeline.set_state(Gst.State.NULL)

    def command(self, cmd, ack):
        if cmd in ("pause", "resume"):
            with self.cond:
                self.paused = cmd == "pause"
        elif cmd == "stop":
            self.stop()
        elif cmd == "quit":
            self.stop()
            if ack:
                say("ok quit")
            self.done.set()
            return
        else:
            say(f"error unknown command: {cmd}")
            return
        if ack:
            say(f"ok {cmd}")

    def run(self):
        def on_signal(*_):
            self.done.set()

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
        if self.pipeline.set_state(Gst.State.PLAYING) == Gst.StateChangeReturn.FAILURE:
            raise SystemExit("gst_camera_server: the pipeline does not start")
        threading.Thread(target=self.produce, name="frames", daemon=True).start()
        threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.1}, name="http", daemon=True).start()
        say(f"url http://127.0.0.1:{self.port}/cam.mjpg")
        read_commands(self.command)
        while not self.done.wait(0.2):
            pass
        with self.cond:
            self.stopped = True
            self.cond.notify_all()
        self.pipeline.set_state(Gst.State.NULL)


def main():
    p = argparse.ArgumentParser(description="A GStreamer RTSP / MJPEG camera stand-in.")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--rtsp", action="store_true", help="serve RTSP (JPEG over RTP) at /cam")
    mode.add_argument("--mjpeg", action="store_true", help="serve MJPEG over HTTP at /cam.mjpg")
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--fps", type=int, default=15)
    p.add_argument("--pattern", default="smpte", help="a videotestsrc pattern nick (smpte, ball, red, ...)")
    p.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1, 0 for a free one")
    a = p.parse_args()
    if a.width <= 0 or a.height <= 0 or a.fps <= 0:
        p.error("--width, --height and --fps must be positive")
    if a.rtsp and (a.width % 8 or a.height % 8 or a.width > 2040 or a.height > 2040):
        p.error("--rtsp (RFC 2435) needs a width and height that are multiples of 8, at most 2040")
    Gst.init(None)
    src = Gst.ElementFactory.make("videotestsrc")
    if src is None:
        raise SystemExit("gst_camera_server: videotestsrc is missing (gstreamer1.0-plugins-base)")
    nicks = [v.value_nick for v in type(src.get_property("pattern")).__enum_values__.values()]
    if a.pattern not in nicks:
        p.error(f"--pattern must be one of {', '.join(nicks)}")
    camera = RtspCamera(a) if a.rtsp else MjpegCamera(a)
    camera.run()
    sys.stdout.flush()


if __name__ == "__main__":
    main()
