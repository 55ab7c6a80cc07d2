float32[25] positions
