//! A client of the openpi policy server protocol: a websocket on which the
//! server first sends its metadata, then answers each observation with an
//! action chunk. Messages are msgpack; arrays are numpy's, as openpi-client
//! packs them: a map with the binary keys `__ndarray__` (true), `data` (the
//! raw bytes), `dtype` (numpy's type string, such as `<f4`) and `shape`.
//! Every wait has a limit: a server that stalls, closes or answers what is
//! not an action chunk is a clear error, never a hang.

use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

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
    /// No answer within the limit.
    #[error("policy server {url}: no answer within {seconds} s")]
    Stalled {
        /// The server.
        url: String,
        /// The limit.
        seconds: f64,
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

/// A connection to a policy server.
pub struct PolicyClient {
    url: String,
    socket: WebSocket<TcpStream>,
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
    /// waiting at most `timeout` for each.
    pub fn connect(url: &str, timeout: Duration) -> Result<Self, PolicyError> {
        let rest = url
            .strip_prefix("ws://")
            .ok_or_else(|| PolicyError::Address(url.to_string()))?;
        let host_port = rest.split('/').next().unwrap_or_default();
        let connect = |message: String| PolicyError::Connect {
            url: url.to_string(),
            message,
        };
        let addr = host_port
            .to_socket_addrs()
            .map_err(|_| PolicyError::Address(url.to_string()))?
            .next()
            .ok_or_else(|| PolicyError::Address(url.to_string()))?;
        let stream =
            TcpStream::connect_timeout(&addr, timeout).map_err(|e| connect(e.to_string()))?;
        stream
            .set_read_timeout(Some(timeout))
            .and_then(|_| stream.set_write_timeout(Some(timeout)))
            .map_err(|e| connect(e.to_string()))?;
        let (socket, _) = tungstenite::client(url, stream).map_err(|e| connect(e.to_string()))?;
        let mut client = Self {
            url: url.to_string(),
            socket,
            timeout,
            metadata: Value::Nil,
        };
        let first = client.receive()?;
        client.metadata =
            decode(&first).map_err(|m| client.protocol(format!("its metadata: {m}")))?;
        Ok(client)
    }

    /// The server's metadata (whatever it sent first).
    pub fn metadata(&self) -> &Value {
        &self.metadata
    }

    /// The action chunk for `observation`: `[horizon][action_dim]`.
    pub fn infer(&mut self, observation: &[(&str, Field)]) -> Result<Vec<Vec<f64>>, PolicyError> {
        let message = encode_observation(observation);
        self.socket
            .send(Message::binary(message))
            .map_err(|e| self.transport(e))?;
        let bytes = self.receive()?;
        let reply = decode(&bytes).map_err(|m| self.protocol(m))?;
        actions_of(&reply).map_err(|m| self.protocol(m))
    }

    /// The next binary message, with text as the server's error.
    fn receive(&mut self) -> Result<Vec<u8>, PolicyError> {
        loop {
            let message = self.socket.read().map_err(|e| self.transport(e))?;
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

    fn transport(&self, e: tungstenite::Error) -> PolicyError {
        use tungstenite::Error as E;
        match e {
            E::Io(io)
                if matches!(
                    io.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                PolicyError::Stalled {
                    url: self.url.clone(),
                    seconds: self.timeout.as_secs_f64(),
                }
            }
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

impl Drop for PolicyClient {
    /// Says goodbye with a close frame, as a well-behaved client does.
    fn drop(&mut self) {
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
