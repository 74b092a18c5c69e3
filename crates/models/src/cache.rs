//! A content-addressed cache of model answers: the digest of everything that
//! determines an answer (provider, model, request, images, seed) names a
//! file holding it, so a re-run with the same inputs repeats exactly and
//! costs nothing.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// The cache folder, or none when caching is off.
#[derive(Clone, Debug, Default)]
pub struct CallCache {
    dir: Option<PathBuf>,
}

impl CallCache {
    /// A cache in `dir` (created on first write).
    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: Some(dir.into()),
        }
    }

    /// No caching: every call goes to the service.
    pub fn off() -> Self {
        Self { dir: None }
    }

    /// The folder, when caching is on.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The stored answer under `key` with extension `ext`.
    pub fn get(&self, key: &str, ext: &str) -> Option<Vec<u8>> {
        std::fs::read(self.dir.as_ref()?.join(format!("{key}.{ext}"))).ok()
    }

    /// Stores `bytes` under `key`; a failure to write only loses the cache
    /// entry, never the answer.
    pub fn put(&self, key: &str, ext: &str, bytes: &[u8]) {
        let Some(dir) = &self.dir else { return };
        let write = || -> std::io::Result<()> {
            std::fs::create_dir_all(dir)?;
            let tmp = dir.join(format!("{key}.{ext}.tmp{}", std::process::id()));
            std::fs::write(&tmp, bytes)?;
            std::fs::rename(tmp, dir.join(format!("{key}.{ext}")))
        };
        if let Err(e) = write() {
            tracing::warn!("model cache {}: {e}", dir.display());
        }
    }
}

/// Hex SHA-256 of the parts, each length-prefixed so boundaries count.
pub fn digest(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    hex(&h.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stores_and_finds_answers_by_digest() {
        let dir = tempfile::tempdir().unwrap();
        let cache = CallCache::at(dir.path().join("c"));
        let k = digest(&[b"openai", b"{\"a\":1}"]);
        assert_ne!(k, digest(&[b"openai{", b"\"a\":1}"]));
        assert!(cache.get(&k, "json").is_none());
        cache.put(&k, "json", b"answer");
        assert_eq!(cache.get(&k, "json").unwrap(), b"answer");
        let off = CallCache::off();
        off.put(&k, "json", b"x");
        assert!(off.get(&k, "json").is_none());
    }
}
