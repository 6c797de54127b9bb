this is not XML: <robot name="x"
