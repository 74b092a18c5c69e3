//! A client of the openpi policy server protocol: a websocket on which the
//! server first sends its metadata, then answers each observation with an
//! action chunk. Messages are msgpack; arrays are numpy's, as openpi-client
//! packs them: a map with the binary keys `__ndarray__` (true), `data` (the
//! raw bytes), `dtype` (numpy's type string, such as `<f4`) and `shape`.
//! Every wait has a limit: a server that stalls, closes or answers what is
//! not an action chunk is a clear error, never a hang. The limit is a
//! deadline for the answer as a whole (from connecting to the metadata, and
//! from sending an observation to its complete action chunk), not for each
//! read: a server that stops answering but keeps the connection alive with
//! websocket pings still runs out of time.
// No panic on data, a peer or the system reaches a user: the
// few exceptions carry an `allow` with their reason.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use rmpv::Value;
use tungstenite::{Message, WebSocket};

/// Why the policy could not be asked.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The address is not `ws://HOST:PORT[/PATH]`.
    #[error("policy address \"{0}\": expected ws://HOST:PORT")]
    Address(String),
    /// No connection, or the websocket handshake failed.
    #[error("policy server {url}: {message}")]
    Connect {
        /// The server.
        url: String,
        /// What happened.
        message: String,
    },
    /// No complete answer within the deadline (pings and other control
    /// frames do not extend it).
    #[error("policy server {url}: no answer within {seconds} s {waiting}")]
    Stalled {
        /// The server.
        url: String,
        /// The deadline, seconds.
        seconds: f64,
        /// What the deadline was for, such as "of sending the observation".
        waiting: &'static str,
    },
    /// The server closed the connection.
    #[error("policy server {url} closed the connection{}", reason.as_deref().map(|r| format!(": {r}")).unwrap_or_default())]
    Closed {
        /// The server.
        url: String,
        /// Its reason, when it gave one.
        reason: Option<String>,
    },
    /// The server reported an error (openpi servers send it as text).
    #[error("policy server {url} failed: {message}")]
    Server {
        /// The server.
        url: String,
        /// Its message.
        message: String,
    },
    /// An answer that is not what the protocol says.
    #[error("policy server {url}: {message}")]
    Protocol {
        /// The server.
        url: String,
        /// What was wrong.
        message: String,
    },
}

/// A numpy array to send: float32 or uint8 data with its shape.
#[derive(Clone, Debug, PartialEq)]
pub enum Array {
    /// 32-bit floats.
    F32 {
        /// Row-major values.
        data: Vec<f32>,
        /// The shape.
        shape: Vec<usize>,
    },
    /// Bytes (images, height x width x 3).
    U8 {
        /// Row-major values.
        data: Vec<u8>,
        /// The shape.
        shape: Vec<usize>,
    },
}

/// One value of an observation.
#[derive(Clone, Debug, PartialEq)]
pub enum Field {
    /// A numpy array.
    Array(Array),
    /// Text (the prompt).
    Text(String),
}

/// What the connect deadline covers.
const CONNECTING: &str = "of connecting (the websocket handshake and the server's metadata)";
/// What an answer's deadline covers.
const ANSWERING: &str =
    "of sending the observation (a deadline for the whole answer, which pings do not extend)";

/// A TCP stream on which every read and write ends by one deadline: each
/// sets the socket's timeout to the time left, so however many reads an
/// answer takes (pings between them included), the answer as a whole waits
/// no longer than the deadline.
#[derive(Debug)]
struct DeadlineStream {
    stream: TcpStream,
    deadline: Instant,
}

impl DeadlineStream {
    /// The time left, or `TimedOut` once the deadline has passed.
    fn left(&self) -> std::io::Result<Duration> {
        self.deadline
            .checked_duration_since(Instant::now())
            .filter(|d| !d.is_zero())
            .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::TimedOut))
    }
}

/// A socket timeout (`WouldBlock` on Unix, `TimedOut` on Windows) is the
/// deadline passing.
fn timed_out(e: std::io::Error) -> std::io::Error {
    if e.kind() == std::io::ErrorKind::WouldBlock {
        std::io::Error::from(std::io::ErrorKind::TimedOut)
    } else {
        e
    }
}

impl Read for DeadlineStream {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let left = self.left()?;
        self.stream.set_read_timeout(Some(left))?;
        self.stream.read(buf).map_err(timed_out)
    }
}

impl Write for DeadlineStream {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let left = self.left()?;
        self.stream.set_write_timeout(Some(left))?;
        self.stream.write(buf).map_err(timed_out)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.stream.flush()
    }
}

/// A connection to a policy server.
pub struct PolicyClient {
    url: String,
    socket: WebSocket<DeadlineStream>,
    timeout: Duration,
    metadata: Value,
}

impl std::fmt::Debug for PolicyClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyClient")
            .field("url", &self.url)
            .finish()
    }
}

impl PolicyClient {
    /// Connects to `url` (`ws://HOST:PORT`) and reads the server's metadata,
    /// all within `timeout`; each later answer has `timeout` too.
    pub fn connect(url: &str, timeout: Duration) -> Result<Self, PolicyError> {
        let deadline = Instant::now() + timeout;
        let rest = url
            .strip_prefix("ws://")
            .ok_or_else(|| PolicyError::Address(url.to_string()))?;
        let host_port = rest.split('/').next().unwrap_or_default();
        let connect = |message: String| PolicyError::Connect {
            url: url.to_string(),
            message,
        };
        let stalled = || PolicyError::Stalled {
            url: url.to_string(),
            seconds: timeout.as_secs_f64(),
            waiting: CONNECTING,
        };
        let addr = host_port
            .to_socket_addrs()
            .map_err(|_| PolicyError::Address(url.to_string()))?
            .next()
            .ok_or_else(|| PolicyError::Address(url.to_string()))?;
        let left = deadline
            .checked_duration_since(Instant::now())
            .filter(|d| !d.is_zero())
            .ok_or_else(stalled)?;
        let stream = TcpStream::connect_timeout(&addr, left).map_err(|e| {
            if e.kind() == std::io::ErrorKind::TimedOut {
                stalled()
            } else {
                connect(e.to_string())
            }
        })?;
        let stream = DeadlineStream { stream, deadline };
        let socket = match tungstenite::client(url, stream) {
            Ok((socket, _)) => socket,
            Err(tungstenite::HandshakeError::Interrupted(_)) => return Err(stalled()),
            Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Io(io)))
                if is_timeout(&io) =>
            {
                return Err(stalled())
            }
            Err(tungstenite::HandshakeError::Failure(e)) => return Err(connect(e.to_string())),
        };
        let mut client = Self {
            url: url.to_string(),
            socket,
            timeout,
            metadata: Value::Nil,
        };
        let first = client.receive(CONNECTING)?;
        client.metadata =
            decode(&first).map_err(|m| client.protocol(format!("its metadata: {m}")))?;
        Ok(client)
    }

    /// The server's metadata (whatever it sent first).
    pub fn metadata(&self) -> &Value {
        &self.metadata
    }

    /// The action chunk for `observation`: `[horizon][action_dim]`, the
    /// whole of it within the client's timeout of sending the observation.
    pub fn infer(&mut self, observation: &[(&str, Field)]) -> Result<Vec<Vec<f64>>, PolicyError> {
        let message = encode_observation(observation);
        self.socket.get_mut().deadline = Instant::now() + self.timeout;
        self.socket
            .send(Message::binary(message))
            .map_err(|e| self.transport(e, ANSWERING))?;
        let bytes = self.receive(ANSWERING)?;
        let reply = decode(&bytes).map_err(|m| self.protocol(m))?;
        actions_of(&reply).map_err(|m| self.protocol(m))
    }

    /// The next binary message, with text as the server's error, by the
    /// stream's deadline: control frames are answered (tungstenite queues
    /// the pong) and skipped, but the deadline stays where it was.
    fn receive(&mut self, waiting: &'static str) -> Result<Vec<u8>, PolicyError> {
        loop {
            let message = self.socket.read().map_err(|e| self.transport(e, waiting))?;
            match message {
                Message::Binary(b) => return Ok(b.to_vec()),
                Message::Text(t) => {
                    return Err(PolicyError::Server {
                        url: self.url.clone(),
                        message: t.as_str().chars().take(500).collect(),
                    })
                }
                Message::Close(frame) => {
                    return Err(PolicyError::Closed {
                        url: self.url.clone(),
                        reason: frame
                            .map(|f| f.reason.to_string())
                            .filter(|r| !r.is_empty()),
                    })
                }
                Message::Ping(_) | Message::Pong(_) | Message::Frame(_) => {}
            }
        }
    }

    fn transport(&self, e: tungstenite::Error, waiting: &'static str) -> PolicyError {
        use tungstenite::Error as E;
        match e {
            E::Io(io) if is_timeout(&io) => PolicyError::Stalled {
                url: self.url.clone(),
                seconds: self.timeout.as_secs_f64(),
                waiting,
            },
            E::ConnectionClosed | E::AlreadyClosed => PolicyError::Closed {
                url: self.url.clone(),
                reason: None,
            },
            E::Protocol(p) => PolicyError::Closed {
                url: self.url.clone(),
                reason: Some(p.to_string()),
            },
            other => PolicyError::Connect {
                url: self.url.clone(),
                message: other.to_string(),
            },
        }
    }

    fn protocol(&self, message: String) -> PolicyError {
        PolicyError::Protocol {
            url: self.url.clone(),
            message,
        }
    }
}

/// Whether an I/O error is a deadline passing.
fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

impl Drop for PolicyClient {
    /// Says goodbye with a close frame, as a well-behaved client does (a
    /// second at most, even after a stall).
    fn drop(&mut self) {
        self.socket.get_mut().deadline = Instant::now() + self.timeout.min(Duration::from_secs(1));
        let _ = self.socket.close(None);
        let _ = self.socket.flush();
    }
}

/// An array as openpi-client's `msgpack_numpy` packs it.
fn encode_array(a: &Array) -> Value {
    let (data, dtype, shape) = match a {
        Array::F32 { data, shape } => (
            data.iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>(),
            "<f4",
            shape,
        ),
        Array::U8 { data, shape } => (data.clone(), "|u1", shape),
    };
    let key = |k: &str| Value::Binary(k.as_bytes().to_vec());
    Value::Map(vec![
        (key("__ndarray__"), Value::Boolean(true)),
        (key("data"), Value::Binary(data)),
        (key("dtype"), Value::from(dtype)),
        (
            key("shape"),
            Value::Array(shape.iter().map(|d| Value::from(*d as u64)).collect()),
        ),
    ])
}

/// The observation as one msgpack message.
pub fn encode_observation(observation: &[(&str, Field)]) -> Vec<u8> {
    let map = Value::Map(
        observation
            .iter()
            .map(|(k, v)| {
                let value = match v {
                    Field::Array(a) => encode_array(a),
                    Field::Text(t) => Value::from(t.as_str()),
                };
                (Value::from(*k), value)
            })
            .collect(),
    );
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = rmpv::encode::write_value(&mut out, &map);
    out
}

fn decode(bytes: &[u8]) -> Result<Value, String> {
    let mut cursor = bytes;
    let v = rmpv::decode::read_value(&mut cursor)
        .map_err(|e| format!("the answer is not msgpack ({e})"))?;
    if !cursor.is_empty() {
        return Err(format!(
            "the answer is not msgpack ({} bytes after its first value)",
            cursor.len()
        ));
    }
    Ok(v)
}

/// The value under `key` of a map whose keys are text or bytes.
fn get<'v>(map: &'v Value, key: &str) -> Option<&'v Value> {
    map.as_map()?.iter().find_map(|(k, v)| {
        let matches = match k {
            Value::String(s) => s.as_str() == Some(key),
            Value::Binary(b) => b.as_slice() == key.as_bytes(),
            _ => false,
        };
        matches.then_some(v)
    })
}

/// `actions`, a numpy array of shape [horizon, action_dim] (float32 or
/// float64), as rows.
fn actions_of(reply: &Value) -> Result<Vec<Vec<f64>>, String> {
    let a = get(reply, "actions").ok_or("the answer has no \"actions\"")?;
    if get(a, "__ndarray__").and_then(Value::as_bool) != Some(true) {
        return Err("\"actions\" is not a numpy array".into());
    }
    let data = match get(a, "data") {
        Some(Value::Binary(b)) => b,
        _ => return Err("\"actions\" has no data".into()),
    };
    let dtype = get(a, "dtype")
        .and_then(Value::as_str)
        .ok_or("\"actions\" has no dtype")?;
    let shape: Vec<usize> = get(a, "shape")
        .and_then(Value::as_array)
        .ok_or("\"actions\" has no shape")?
        .iter()
        .map(|d| d.as_u64().map(|d| d as usize))
        .collect::<Option<_>>()
        .ok_or("\"actions\" has a shape that is not whole numbers")?;
    let [horizon, dim] = shape[..] else {
        return Err(format!(
            "\"actions\" has shape {shape:?}, not [horizon, action_dim]"
        ));
    };
    let values: Vec<f64> = match dtype {
        "<f4" => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect(),
        "<f8" => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect(),
        other => {
            return Err(format!(
                "\"actions\" has dtype {other}, not float32 or float64"
            ))
        }
    };
    if values.len() != horizon * dim || horizon == 0 || dim == 0 {
        return Err(format!(
            "\"actions\" holds {} values for shape [{horizon}, {dim}]",
            values.len()
        ));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err("\"actions\" holds a value that is not a finite number".into());
    }
    Ok(values.chunks(dim).map(<[f64]>::to_vec).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actions_reply(dtype: &str, bytes: Vec<u8>, shape: &[u64]) -> Value {
        let key = |k: &str| Value::Binary(k.as_bytes().to_vec());
        Value::Map(vec![(
            Value::from("actions"),
            Value::Map(vec![
                (key("__ndarray__"), Value::Boolean(true)),
                (key("data"), Value::Binary(bytes)),
                (key("dtype"), Value::from(dtype)),
                (
                    key("shape"),
                    Value::Array(shape.iter().map(|d| Value::from(*d)).collect()),
                ),
            ]),
        )])
    }

    #[test]
    fn action_chunks_are_read_as_rows_and_bad_ones_are_named() {
        let bytes: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let rows = actions_of(&actions_reply("<f4", bytes.clone(), &[3, 2])).unwrap();
        assert_eq!(rows, [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]);
        let e = actions_of(&actions_reply("<f4", bytes.clone(), &[4, 2])).unwrap_err();
        assert!(e.contains("holds 6 values"), "{e}");
        let e = actions_of(&actions_reply("<i8", bytes, &[3, 2])).unwrap_err();
        assert!(e.contains("dtype <i8"), "{e}");
        assert!(actions_of(&Value::Map(vec![]))
            .unwrap_err()
            .contains("no \"actions\""));
    }

    /// A server that answers the websocket handshake, sends its metadata
    /// unless `silent`, and then never answers, pinging every 100 ms until
    /// the client goes. Returns its address and, once the client has gone,
    /// how many pings the client answered.
    fn pinging_server(silent: bool) -> (String, std::thread::JoinHandle<usize>) {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let url = format!("ws://{}", listener.local_addr().unwrap());
        let server = std::thread::spawn(move || {
            let (stream, _) = listener.accept().unwrap();
            let mut ws = tungstenite::accept(stream).unwrap();
            ws.get_ref()
                .set_read_timeout(Some(Duration::from_millis(100)))
                .unwrap();
            if !silent {
                ws.send(Message::binary(encode_observation(&[(
                    "policy",
                    Field::Text("stuck".into()),
                )])))
                .unwrap();
            }
            let started = Instant::now();
            let mut pongs = 0;
            while started.elapsed() < Duration::from_secs(20) {
                if ws.send(Message::Ping(Vec::new().into())).is_err() {
                    break;
                }
                match ws.read() {
                    Ok(Message::Pong(_)) => pongs += 1,
                    Ok(Message::Close(_)) => break,
                    Ok(_) => {}
                    Err(tungstenite::Error::Io(e)) if is_timeout(&e) => {}
                    Err(_) => break,
                }
            }
            pongs
        });
        (url, server)
    }

    #[test]
    fn pings_do_not_extend_the_deadline_of_an_answer() {
        let timeout = Duration::from_secs(1);
        let in_time = |took: Duration| {
            assert!(took >= timeout, "{took:?}");
            assert!(took < timeout + Duration::from_millis(800), "{took:?}");
        };
        // No metadata after the handshake.
        let (url, server) = pinging_server(true);
        let started = Instant::now();
        let e = PolicyClient::connect(&url, timeout).unwrap_err();
        in_time(started.elapsed());
        let said = e.to_string();
        assert!(
            said.contains(&url) && said.contains("no answer within 1 s of connecting"),
            "{said}"
        );
        assert!(server.join().unwrap() >= 3, "the client answered the pings");
        // The metadata, then no action chunk.
        let (url, server) = pinging_server(false);
        let mut client = PolicyClient::connect(&url, timeout).unwrap();
        let started = Instant::now();
        let e = client
            .infer(&[("prompt", Field::Text("push".into()))])
            .unwrap_err();
        in_time(started.elapsed());
        let said = e.to_string();
        assert!(
            said.contains(&url) && said.contains("no answer within 1 s of sending the observation"),
            "{said}"
        );
        assert!(matches!(e, PolicyError::Stalled { seconds, .. } if seconds == 1.0));
        drop(client);
        assert!(server.join().unwrap() >= 3, "the client answered the pings");
    }

    #[test]
    fn observations_pack_arrays_with_binary_keys_as_openpi_client_does() {
        let bytes = encode_observation(&[
            ("prompt", Field::Text("pick the cube".into())),
            (
                "observation/state",
                Field::Array(Array::F32 {
                    data: vec![0.5, -1.0],
                    shape: vec![2],
                }),
            ),
        ]);
        let v = decode(&bytes).unwrap();
        assert_eq!(
            get(&v, "prompt").and_then(Value::as_str),
            Some("pick the cube")
        );
        let state = get(&v, "observation/state").unwrap();
        let first_key = &state.as_map().unwrap()[0].0;
        assert_eq!(first_key, &Value::Binary(b"__ndarray__".to_vec()));
        assert_eq!(get(state, "dtype").and_then(Value::as_str), Some("<f4"));
    }
}
