"""MCAP capture format: cameras, writer, reader with random access and validation, importers."""
