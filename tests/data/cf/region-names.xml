<?xml version="1.0"?>
<!-- Empty CF region-name table: woundflow files use no region names (the tests run offline). -->
<standardized_region_name_table>
   <version_number>4</version_number>
   <date>2023-05-05</date>
</standardized_region_name_table>
