//! One regression tree grown best-first on binned features from squared-error
//! gradients, with histogram subtraction.

use serde::{Deserialize, Serialize};

/// A node of a fitted tree.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// Feature index a split tests; unused in leaves.
    pub feature: u16,
    /// Rows with bin `<= bin` go left.
    pub bin: u8,
    /// The same test on raw values: `x <= threshold` goes left.
    pub threshold: f32,
    /// Left child index (0 marks a leaf).
    pub left: u32,
    /// Right child index.
    pub right: u32,
    /// Leaf value (already scaled by the learning rate).
    pub value: f32,
}

/// A fitted regression tree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    /// Nodes; the root is first.
    pub nodes: Vec<Node>,
}

impl Tree {
    /// Prediction for raw feature values.
    #[inline]
    pub fn predict(&self, x: &[f32]) -> f32 {
        let mut i = 0;
        loop {
            let n = &self.nodes[i];
            if n.left == 0 {
                return n.value;
            }
            i = if x[n.feature as usize] <= n.threshold {
                n.left
            } else {
                n.right
            } as usize;
        }
    }

    /// Prediction for a row of bin indices.
    #[inline]
    pub fn predict_binned(&self, row: &[u8]) -> f32 {
        let mut i = 0;
        loop {
            let n = &self.nodes[i];
            if n.left == 0 {
                return n.value;
            }
            i = if row[n.feature as usize] <= n.bin {
                n.left
            } else {
                n.right
            } as usize;
        }
    }
}

/// Settings of tree growth.
#[derive(Clone, Copy, Debug)]
pub struct TreeParams {
    /// Most leaves per tree.
    pub max_leaf_nodes: usize,
    /// Fewest training rows per leaf.
    pub min_samples_leaf: usize,
    /// L2 penalty on leaf values.
    pub l2_regularization: f64,
    /// Scale of leaf values.
    pub learning_rate: f64,
}

/// One histogram cell: eight bytes, so a feature's 256 cells span 2 KiB and
/// a whole histogram stays in the L2 cache.
#[derive(Clone, Copy, Default)]
#[repr(C)]
struct Bin {
    grad: f32,
    count: u32,
}

#[derive(Clone, Copy)]
struct Split {
    gain: f64,
    feature: usize,
    bin: u8,
}

struct Leaf {
    node: usize,
    start: usize,
    end: usize,
    grad: f64,
    hist: Vec<Bin>,
    split: Option<Split>,
}

/// Reusable buffers and the data one output's trees are grown on.
pub struct Grower<'a> {
    binned: &'a [u8],
    features: usize,
    bins_per_feature: Vec<usize>,
    thresholds: &'a dyn Fn(usize, u8) -> f32,
    params: TreeParams,
    indices: Vec<u32>,
    scratch: Vec<u32>,
    pool: Vec<Vec<Bin>>,
    /// `1 / (n + l2)` for every row count `n`: split gains without divisions.
    inverse_counts: Vec<f64>,
}

const BINS: usize = 256;

impl<'a> Grower<'a> {
    /// A grower over row-major bins of `rows` training rows.
    pub fn new(
        binned: &'a [u8],
        features: usize,
        bins_per_feature: Vec<usize>,
        thresholds: &'a dyn Fn(usize, u8) -> f32,
        params: TreeParams,
    ) -> Self {
        let rows = binned.len() / features;
        Self {
            binned,
            features,
            bins_per_feature,
            thresholds,
            params,
            indices: (0..rows as u32).collect(),
            scratch: vec![0; rows],
            pool: Vec::new(),
            inverse_counts: (0..=rows)
                .map(|n| 1.0 / (n as f64 + params.l2_regularization).max(f64::MIN_POSITIVE))
                .collect(),
        }
    }

    fn take_hist(&mut self) -> Vec<Bin> {
        match self.pool.pop() {
            Some(mut h) => {
                h.iter_mut().for_each(|b| *b = Bin::default());
                h
            }
            None => vec![Bin::default(); self.features * BINS],
        }
    }

    fn build_hist(&mut self, start: usize, end: usize, grad: &[f32]) -> Vec<Bin> {
        let mut hist = self.take_hist();
        let f = self.features;
        let mut add = |i: usize| {
            let g = grad[i];
            let row = &self.binned[i * f..(i + 1) * f];
            for (cells, &b) in hist.chunks_exact_mut(BINS).zip(row) {
                let cell = &mut cells[b as usize];
                cell.grad += g;
                cell.count += 1;
            }
        };
        if end - start == self.indices.len() {
            // The root: every row, in memory order.
            (0..end).for_each(&mut add);
        } else {
            self.indices[start..end]
                .iter()
                .for_each(|&i| add(i as usize));
        }
        hist
    }

    fn best_split(&self, hist: &[Bin], grad: f64, count: usize) -> Option<Split> {
        let min = self.params.min_samples_leaf as u32;
        if count < 2 * self.params.min_samples_leaf {
            return None;
        }
        let total = count as u32;
        let inv = &self.inverse_counts;
        let parent = grad * grad * inv[count];
        let mut best: Option<Split> = None;
        let mut best_gain = 1e-12;
        // Four features at a time: their running sums are independent chains,
        // so the additions overlap instead of waiting on each other. Cells past
        // a feature's last bin are empty, and a split there leaves no row on
        // the right, so scanning every feature to the same end is safe.
        const LANES: usize = 4;
        let widest = self.bins_per_feature.iter().copied().max().unwrap_or(1);
        for first in (0..self.features).step_by(LANES) {
            let lanes = LANES.min(self.features - first);
            let mut gl = [0.0f64; LANES];
            let mut nl = [0u32; LANES];
            let mut lane_best = [(f64::NEG_INFINITY, 0usize); LANES];
            for b in 0..widest - 1 {
                for l in 0..lanes {
                    let cell = hist[(first + l) * BINS + b];
                    gl[l] += cell.grad as f64;
                    nl[l] += cell.count;
                    let nr = total - nl[l];
                    let gr = grad - gl[l];
                    let gain = gl[l] * gl[l] * inv[nl[l] as usize] + gr * gr * inv[nr as usize];
                    let valid = nl[l] >= min && nr >= min;
                    let gain = if valid { gain } else { f64::NEG_INFINITY };
                    if gain > lane_best[l].0 {
                        lane_best[l] = (gain, b);
                    }
                }
            }
            for (l, (gain, b)) in lane_best.iter().enumerate().take(lanes) {
                let gain = gain - parent;
                if gain > best_gain {
                    best_gain = gain;
                    best = Some(Split {
                        gain,
                        feature: first + l,
                        bin: *b as u8,
                    });
                }
            }
        }
        best
    }

    fn leaf_value(&self, grad: f64, count: usize) -> f32 {
        (-self.params.learning_rate * grad / (count as f64 + self.params.l2_regularization)) as f32
    }

    /// Grows one tree on `grad` (prediction minus target per training row)
    /// and adds its leaf values to `raw` (the training predictions).
    pub fn grow(&mut self, grad: &[f32], raw: &mut [f64]) -> Tree {
        let rows = self.indices.len();
        let total: f64 = grad.iter().map(|g| *g as f64).sum();
        let hist = self.build_hist(0, rows, grad);
        let mut nodes = vec![Node {
            feature: 0,
            bin: 0,
            threshold: 0.0,
            left: 0,
            right: 0,
            value: self.leaf_value(total, rows),
        }];
        let split = self.best_split(&hist, total, rows);
        let mut leaves = vec![Leaf {
            node: 0,
            start: 0,
            end: rows,
            grad: total,
            hist,
            split,
        }];
        let mut done: Vec<Leaf> = Vec::new();
        while leaves.len() + done.len() < self.params.max_leaf_nodes {
            let Some(pick) = leaves
                .iter()
                .enumerate()
                .filter_map(|(i, l)| l.split.map(|s| (i, s.gain)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
            else {
                break;
            };
            let leaf = leaves.swap_remove(pick);
            // Only leaves with a split are picked.
            let Some(s) = leaf.split else {
                done.push(leaf);
                continue;
            };
            // Partition the leaf's rows: bin <= s.bin first.
            let f = self.features;
            let (mut lo, mut hi) = (leaf.start, leaf.end);
            let mut left_grad = 0.0;
            for k in leaf.start..leaf.end {
                let i = self.indices[k] as usize;
                if self.binned[i * f + s.feature] <= s.bin {
                    self.scratch[lo] = i as u32;
                    lo += 1;
                    left_grad += grad[i] as f64;
                } else {
                    hi -= 1;
                    self.scratch[hi] = i as u32;
                }
            }
            self.indices[leaf.start..leaf.end].copy_from_slice(&self.scratch[leaf.start..leaf.end]);
            let mid = lo;
            let right_grad = leaf.grad - left_grad;
            let (n_left, n_right) = (mid - leaf.start, leaf.end - mid);
            // Build the smaller child's histogram; the larger is parent minus smaller.
            let small = if n_left <= n_right {
                (leaf.start, mid)
            } else {
                (mid, leaf.end)
            };
            let small_hist = self.build_hist(small.0, small.1, grad);
            let mut big_hist = leaf.hist;
            for (b, s) in big_hist.iter_mut().zip(&small_hist) {
                b.grad -= s.grad;
                b.count -= s.count;
            }
            let (left_hist, right_hist) = if n_left <= n_right {
                (small_hist, big_hist)
            } else {
                (big_hist, small_hist)
            };
            let left_node = nodes.len();
            nodes[leaf.node].feature = s.feature as u16;
            nodes[leaf.node].bin = s.bin;
            nodes[leaf.node].threshold = (self.thresholds)(s.feature, s.bin);
            nodes[leaf.node].left = left_node as u32;
            nodes[leaf.node].right = left_node as u32 + 1;
            for (g, n) in [(left_grad, n_left), (right_grad, n_right)] {
                nodes.push(Node {
                    feature: 0,
                    bin: 0,
                    threshold: 0.0,
                    left: 0,
                    right: 0,
                    value: self.leaf_value(g, n),
                });
            }
            let left_split = self.best_split(&left_hist, left_grad, n_left);
            let right_split = self.best_split(&right_hist, right_grad, n_right);
            leaves.push(Leaf {
                node: left_node,
                start: leaf.start,
                end: mid,
                grad: left_grad,
                hist: left_hist,
                split: left_split,
            });
            leaves.push(Leaf {
                node: left_node + 1,
                start: mid,
                end: leaf.end,
                grad: right_grad,
                hist: right_hist,
                split: right_split,
            });
            // Leaves without a split never change again: free their histograms.
            let mut k = 0;
            while k < leaves.len() {
                if leaves[k].split.is_none() {
                    let mut l = leaves.swap_remove(k);
                    self.pool.push(std::mem::take(&mut l.hist));
                    done.push(l);
                } else {
                    k += 1;
                }
            }
        }
        for mut l in leaves.into_iter().chain(done) {
            let v = nodes[l.node].value as f64;
            for &i in &self.indices[l.start..l.end] {
                raw[i as usize] += v;
            }
            if !l.hist.is_empty() {
                self.pool.push(std::mem::take(&mut l.hist));
            }
        }
        Tree { nodes }
    }
}
