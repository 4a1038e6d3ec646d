<?xml version="1.0"?>
<!-- Empty CF area-type table: woundflow files use no area types (the tests run offline). -->
<area_type_table>
   <version_number>10</version_number>
   <date>2023-05-05</date>
</area_type_table>
