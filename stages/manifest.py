"""DVC stage `manifest`: data/raw -> data/manifests/{videos,frames}.parquet, metrics/data.json (with data/sides' sizes)."""

from seepp.core.errors import run_stage
from seepp.core.files import write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import DATA_METRICS, MANIFEST_DIR, RAW_DIR, SIDES_DIR
from seepp.core.tracking import tracked_run
from seepp.data.manifest import build_manifest


def main():
    data = load_params().data
    with tracked_run("manifest", {"data": as_mapping(data)}) as run:
        metrics = build_manifest(data, RAW_DIR, MANIFEST_DIR, SIDES_DIR)
        run.log_metrics(metrics)
    write_metrics(DATA_METRICS, metrics, first=("videos", "words", "splits"))
    print(f"manifests: {metrics['videos']} videos, {metrics['frames']} frames, {metrics['words']} words")


if __name__ == "__main__":
    run_stage(main)
