"""DVC stage `manifest`: data/raw -> data/manifests/{videos,frames}.parquet, metrics/data.json."""

from seepp.config import DATA_METRICS, MANIFEST_DIR, RAW_DIR, load_params
from seepp.data.manifest import build_manifest
from seepp.errors import run_or_exit
from seepp.files import write_json


def main():
    metrics = build_manifest(load_params(), RAW_DIR, MANIFEST_DIR)
    write_json(DATA_METRICS, metrics)
    print(f"manifests: {metrics['videos']} videos, {metrics['frames']} frames, {metrics['words']} words")


if __name__ == "__main__":
    run_or_exit(main)
