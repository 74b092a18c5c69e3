//! The adapter cache is keyed by everything that makes an adapter: a
//! cached one is used while its embodiment description, collection
//! settings and keypoint source are the same, and made again, saying what
//! changed, when any of them differs (a keypoint moved to another link of
//! the same count, another sample count, a model from before adapters
//! recorded this).

use std::cell::RefCell;

use indicatif::ProgressBar;
use pa_adapter::cache::{AdapterCache, Progress, MADE_FROM_FILE};
use pa_core::embodiment::KeypointSite;
use pa_sim::collection::SimCollector;

/// The cache's notes of one call.
fn marker_adapter(cache: &AdapterCache, e: &pa_core::Embodiment, samples: usize) -> Vec<String> {
    let notes = RefCell::new(Vec::new());
    let note = |s: &str| notes.borrow_mut().push(s.to_string());
    let bar = |_: &str| ProgressBar::hidden();
    let progress = Progress {
        note: &note,
        bar: &bar,
    };
    let collector = SimCollector {
        progress: ProgressBar::hidden(),
    };
    cache
        .marker_adapter(e, "third-person", samples, &collector, &progress)
        .unwrap();
    notes.into_inner()
}

fn said(notes: &[String], words: &str) -> bool {
    notes.iter().any(|n| n.contains(words))
}

#[test]
fn a_cached_adapter_is_made_again_when_what_made_it_changes_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let cache = AdapterCache::new(dir.path());
    let e = pa_sim::ur3::embodiment();
    let first = marker_adapter(&cache, &e, 60);
    assert!(said(&first, "collecting 60 samples"), "{first:?}");
    let made = cache.dir(&e, "third-person");
    assert!(made.join(MADE_FROM_FILE).exists());

    // The same again: nothing is collected or trained.
    let again = marker_adapter(&cache, &e, 60);
    assert!(again.is_empty(), "{again:?}");

    // A keypoint moved to another link: same count, same feature layout,
    // another adapter.
    let mut moved = e.clone();
    let elbow = moved
        .keypoints
        .iter()
        .position(|k| k.name == "left_elbow")
        .unwrap();
    moved.keypoints[elbow].site = match moved.keypoints[elbow].site {
        KeypointSite::Frame(k) => KeypointSite::Frame(k + 1),
        other => other,
    };
    assert_eq!(moved.feature_count(), e.feature_count());
    let notes = marker_adapter(&cache, &moved, 60);
    assert!(
        said(&notes, "retraining the adapter")
            && said(&notes, "keypoints changed in its description"),
        "{notes:?}"
    );
    assert!(
        said(&notes, "collected for other settings") && said(&notes, "collecting 60 samples again"),
        "the collection is remade too: {notes:?}"
    );

    // Another sample count.
    let notes = marker_adapter(&cache, &moved, 80);
    assert!(
        said(&notes, "collection samples changed (60 -> 80)"),
        "{notes:?}"
    );
    assert!(said(&notes, "samples 60 instead of 80"), "{notes:?}");

    // A model from before adapters recorded what made them.
    std::fs::remove_file(made.join(MADE_FROM_FILE)).unwrap();
    let notes = marker_adapter(&cache, &moved, 80);
    assert!(said(&notes, "made_from.json is missing"), "{notes:?}");
    assert!(
        !said(&notes, "collecting"),
        "the collection still fits: {notes:?}"
    );
    assert!(marker_adapter(&cache, &moved, 80).is_empty());
}

#[test]
fn an_adapter_trained_by_hand_is_used_whatever_sample_count_a_run_asks_for() {
    let dir = tempfile::tempdir().unwrap();
    let cache = AdapterCache::new(dir.path());
    let e = pa_sim::ur3::embodiment();
    // The user's own collection of 50 samples, trained into the cache's folder.
    let data = dir.path().join("mine");
    let options = pa_adapter::CollectOptions {
        samples: 50,
        ..Default::default()
    };
    pa_sim::collection::collect(
        &e,
        &e.ready_joints(),
        &options,
        &data,
        &ProgressBar::hidden(),
    )
    .unwrap();
    let (model, metrics) =
        pa_adapter::train(&e, "third-person", &data, Default::default()).unwrap();
    let path = cache.dir(&e, "third-person").join("model.json");
    pa_adapter::cache::save_trained(&model, &metrics, &path).unwrap();
    pa_adapter::cache::MadeFrom::of_collection(&data, &pa_adapter::source::KeypointSource::Markers)
        .unwrap()
        .save(&path)
        .unwrap();
    assert!(marker_adapter(&cache, &e, 900).is_empty());
    // Another description of the robot is another adapter, by hand or not.
    let mut other = e.clone();
    other.arms[0].link_radius_m += 0.01;
    let notes = marker_adapter(&cache, &other, 60);
    assert!(said(&notes, "arms changed in its description"), "{notes:?}");
}
