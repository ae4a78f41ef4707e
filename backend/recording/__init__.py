"""What a run leaves behind: the SQLite store, the frame archive and the video segments, each
written off the control thread."""
