"""The text encoders (CLIP, MiniLM, one-hot) and See-PP's glyph CLIP, pretrained on rendered glyphs."""
