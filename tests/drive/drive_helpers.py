"""What the drive tests share: the recorded street's size and snow."""

#: The recorded drive: frames, image size (w, h), snow depth (m).
FRAMES, SIZE, DEPTH_M = 16, (480, 144), 0.3
