"""The dataset: rendering videos with the simulator, the Parquet manifests and their schemas, words, splits, frames."""
