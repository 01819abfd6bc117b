"""DVC stage `manifest`: data/raw -> data/manifests/{videos,frames}.parquet, metrics/data.json (with data/sides' sizes)."""

from seepp.core.errors import run_stage
from seepp.core.files import write_metrics
from seepp.core.params import load_params
from seepp.core.paths import DATA_METRICS, MANIFEST_DIR, RAW_DIR, SIDES_DIR
from seepp.data.manifest import build_manifest


def main():
    metrics = build_manifest(load_params().data, RAW_DIR, MANIFEST_DIR, SIDES_DIR)
    write_metrics(DATA_METRICS, metrics, first=("videos", "words", "splits"))
    print(f"manifests: {metrics['videos']} videos, {metrics['frames']} frames, {metrics['words']} words")


if __name__ == "__main__":
    run_stage(main)
