"""Reading and writing records: Recording folders (run.json and one CSV per stream), delimited
text, the other record formats (LabVIEW, TDMS, MATLAB, HDF5, Parquet, WAV) and the JSON documents'
schemas. The only package that knows the Recording's file names."""
