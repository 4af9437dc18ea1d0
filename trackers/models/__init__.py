"""Network code of the Siamese trackers (torch modules, ONNX graph editing); imported only when a tracker is built."""
