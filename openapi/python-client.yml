# openapi-python-client configuration for openapi/openapi.json:
#   openapi-python-client generate --path openapi/openapi.json --config openapi/python-client.yml
# The generator reads text/* answers as str and leaves out media types it does not know;
# SVG plots and NDJSON pages are text, so they are read as str too; PNG plots are bytes.
content_type_overrides:
  image/svg+xml: text/plain
  application/x-ndjson: text/plain
  image/png: application/octet-stream
